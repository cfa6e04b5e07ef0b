/* The commands' options, declared as tables and parsed by one parser
 * (cli/args.c), which also writes each command's --help from its table:
 * every option with its argument, its help line and its default. */
#ifndef DEFORM_CLI_ARGS_H
#define DEFORM_CLI_ARGS_H

#include <stddef.h>
#include <stdio.h>

/* A macro's value as text, for --help: CLI_STR(DF_ARAP_DEFAULT_CG_TOLERANCE)
 * is "1e-6", so the help prints the default the library applies. */
#define CLI_STR_(x) #x
#define CLI_STR(x) CLI_STR_(x)

typedef enum cli_kind {
  CLI_FLAG = 0, /* no value: *(int *)target = 1 */
  CLI_TEXT,     /* *(const char **)target = the value */
  CLI_INT,      /* *(long *)target: a whole number in [lo, hi] */
  CLI_REAL,     /* *(double *)target: a finite number in [lo, hi] */
  CLI_POSITIVE, /* *(double *)target: > 0, and below hi when hi > 0 */
  CLI_CHOICE,   /* *(int *)target = values[k] (k without values) for the k-th of choices */
  CLI_LIST      /* appended to the cli_list at target (a repeatable option) */
} cli_kind;

typedef struct cli_list {
  const char **items;
  size_t count, max;
} cli_list;

typedef struct cli_opt {
  const char *name; /* "--frames" */
  const char *arg;  /* "N" in --help; NULL for a flag (CHOICE: the choices) */
  cli_kind kind;
  void *target;
  const char *help;           /* a line; "\n" starts another, indented */
  const char *def;            /* the default as --help shows it; NULL: none */
  double lo, hi;              /* INT / REAL bounds (POSITIVE: hi is an exclusive bound when > 0) */
  const char *const *choices; /* CHOICE: names, NULL-terminated */
  const int *values;          /* CHOICE: the value of each name; NULL: its index */
  const char *alias;          /* another spelling ("-q"), or NULL */
} cli_opt;

/* Which common options a command takes (its table gets them appended). */
enum {
  CLI_COMMON_CONTEXT = 1u << 0, /* --backend, --device, --check */
  CLI_COMMON_QUIET = 1u << 1,   /* --quiet / -q */
  CLI_COMMON_GLTF = 1u << 2,    /* --allow-outside-paths */
  CLI_COMMON_DEVICE = 1u << 3,  /* --device alone */
  CLI_COMMON_ALL = CLI_COMMON_CONTEXT | CLI_COMMON_QUIET | CLI_COMMON_GLTF
};

typedef struct cli_spec {
  const char *name;     /* "skin": messages say "deform skin: ..." */
  const char *synopsis; /* what follows "usage: deform skin " before the options */
  const char *about;    /* what the command does, lines ending in "\n" */
  const cli_opt *opts;  /* its own options, ending with {0} */
  unsigned common;      /* CLI_COMMON_* */
  unsigned min_args, max_args;
  const char **args;    /* max_args slots: the positional arguments (unset: NULL) */
  const char *arg_what; /* for "deform info: one file at a time (...)": "file" */
  const char *footer;   /* after the options in --help, or NULL */
} cli_spec;

struct cli_common;

/* Parses argv[1..argc) by the spec: options into their targets, common
 * options into *common, positional arguments into spec->args. Returns
 * CLI_GO to go on, or the exit status to return at once: 0 when --help
 * was printed to stdout, 2 (usage) with the message on stderr for an
 * unknown option, a missing or malformed value (naming the option and the
 * value), too few or too many arguments (the usage follows). */
#define CLI_GO (-1)
int cli_parse(const cli_spec *spec, int argc, char **argv, struct cli_common *common);

/* The --help text of a command. */
void cli_help(FILE *f, const cli_spec *spec);

#endif
