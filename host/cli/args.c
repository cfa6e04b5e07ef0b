/* The one option parser of the `deform` commands, and the --help it writes
 * from their tables (cli/args.h). */
#include "args.h"
#include "cli.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

static const char *const backend_names[] = {"auto", "opencl", "reference", NULL};
static const int backend_values[] = {DF_BACKEND_AUTO, DF_BACKEND_OPENCL, DF_BACKEND_REFERENCE};

/* The common options' storage while parsing; copied into cli_common after. */
typedef struct common_values {
  int backend, check, quiet, outside;
  const char *device;
} common_values;

/* The common options a spec takes, as a table over `v` (at most 6 + end). */
static size_t common_table(unsigned which, common_values *v, cli_opt *t) {
  size_t n = 0;
  if (which & CLI_COMMON_CONTEXT) {
    t[n++] = (cli_opt){.name = "--backend",
                       .kind = CLI_CHOICE,
                       .target = &v->backend,
                       .help =
                           "OpenCL, or the double-precision reference path; auto: OpenCL when a device\n"
                           "exists (also DF_BACKEND)",
                       .def = "auto",
                       .choices = backend_names,
                       .values = backend_values};
  }
  if (which & (CLI_COMMON_CONTEXT | CLI_COMMON_DEVICE))
    t[n++] = (cli_opt){.name = "--device",
                       .arg = "P:D|NAME",
                       .kind = CLI_TEXT,
                       .target = &v->device,
                       .help = "platform:device indices or a name substring (also DF_DEVICE)",
                       .def = "the first GPU, else CPU"};
  if (which & CLI_COMMON_CONTEXT)
    t[n++] = (cli_opt){.name = "--check",
                       .kind = CLI_FLAG,
                       .target = &v->check,
                       .help = "run the reference next to every OpenCL run and fail on a difference (also DF_CHECK=1)"};
  if (which & CLI_COMMON_QUIET)
    t[n++] = (cli_opt){.name = "--quiet",
                       .kind = CLI_FLAG,
                       .target = &v->quiet,
                       .help = "no report, no progress, no notices",
                       .alias = "-q"};
  if (which & CLI_COMMON_GLTF)
    t[n++] = (cli_opt){.name = "--allow-outside-paths",
                       .kind = CLI_FLAG,
                       .target = &v->outside,
                       .help = "a glTF's external files may lie outside its folder"};
  t[n] = (cli_opt){0};
  return n;
}

static const cli_opt *find(const cli_opt *t, const char *a) {
  for (; t && t->name; ++t)
    if (!strcmp(a, t->name) || (t->alias && !strcmp(a, t->alias))) return t;
  return NULL;
}

/* "lbs or dqs", "auto, opencl or reference" */
static void choice_list(const char *const *c, char *buf, size_t cap) {
  size_t n = 0;
  while (c[n]) ++n;
  buf[0] = '\0';
  for (size_t k = 0; k < n; ++k) {
    size_t len = strlen(buf);
    snprintf(buf + len, cap - len, "%s%s", k == 0 ? "" : k + 1 == n ? " or " : ", ", c[k]);
  }
}

/* The argument as --help shows it: its name, or the choices. */
static void arg_text(const cli_opt *o, char *buf, size_t cap) {
  buf[0] = '\0';
  if (o->kind == CLI_CHOICE && !o->arg) {
    for (size_t k = 0; o->choices[k]; ++k) {
      size_t len = strlen(buf);
      snprintf(buf + len, cap - len, "%s%s", k ? "|" : "", o->choices[k]);
    }
  } else if (o->arg) {
    snprintf(buf, cap, "%s", o->arg);
  }
}

static int bad_value(const char *cmd, const cli_opt *o, const char *v, const char *expect) {
  fprintf(stderr, "deform %s: %s '%s': expected %s\n", cmd, o->name, v, expect);
  return 2;
}

static int take(const char *cmd, const cli_opt *o, const char *v) {
  char *end;
  char expect[160];
  switch (o->kind) {
    case CLI_FLAG: *(int *)o->target = 1; return 0;
    case CLI_TEXT: *(const char **)o->target = v; return 0;
    case CLI_LIST: {
      cli_list *l = o->target;
      if (l->count == l->max) {
        fprintf(stderr, "deform %s: %s given more than %zu times\n", cmd, o->name, l->max);
        return 2;
      }
      l->items[l->count++] = v;
      return 0;
    }
    case CLI_INT: {
      long x = strtol(v, &end, 10);
      if (end == v || *end || x < (long)o->lo || x > (long)o->hi) {
        if (o->hi >= 1e9)
          snprintf(expect, sizeof expect, "a whole number >= %ld", (long)o->lo);
        else
          snprintf(expect, sizeof expect, "a whole number in %ld..%ld", (long)o->lo, (long)o->hi);
        return bad_value(cmd, o, v, expect);
      }
      *(long *)o->target = x;
      return 0;
    }
    case CLI_REAL: {
      double x = strtod(v, &end);
      const int bounded = o->lo != 0 || o->hi != 0;
      if (end == v || *end || !isfinite(x) || (bounded && (x < o->lo || x > o->hi))) {
        if (!bounded)
          snprintf(expect, sizeof expect, "a number");
        else if (isinf(o->hi))
          snprintf(expect, sizeof expect, "a number >= %g", o->lo);
        else
          snprintf(expect, sizeof expect, "a number in [%g, %g]", o->lo, o->hi);
        return bad_value(cmd, o, v, expect);
      }
      *(double *)o->target = x;
      return 0;
    }
    case CLI_POSITIVE: {
      double x = strtod(v, &end);
      if (end == v || *end || !isfinite(x) || !(x > 0) || (o->hi > 0 && !(x < o->hi))) {
        if (o->hi > 0)
          snprintf(expect, sizeof expect, "a number in (0, %g)", o->hi);
        else
          snprintf(expect, sizeof expect, "a positive number");
        return bad_value(cmd, o, v, expect);
      }
      *(double *)o->target = x;
      return 0;
    }
    case CLI_CHOICE:
      for (size_t k = 0; o->choices[k]; ++k)
        if (!strcmp(v, o->choices[k])) {
          *(int *)o->target = o->values ? o->values[k] : (int)k;
          return 0;
        }
      choice_list(o->choices, expect, sizeof expect);
      return bad_value(cmd, o, v, expect);
  }
  return 2;
}

int cli_parse(const cli_spec *spec, int argc, char **argv, cli_common *common) {
  common_values cv = {common->options.backend, 0, 0, 0, NULL};
  cli_opt ct[8];
  common_table(spec->common, &cv, ct);
  unsigned nargs = 0;
  for (unsigned k = 0; k < spec->max_args; ++k) spec->args[k] = NULL;
  for (int i = 1; i < argc; ++i) {
    const char *a = argv[i];
    if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
      cli_help(stdout, spec);
      return 0;
    }
    const cli_opt *o = find(spec->opts, a);
    if (!o) o = find(ct, a);
    if (o) {
      const char *v = NULL;
      if (o->kind != CLI_FLAG) {
        if (i + 1 >= argc) {
          char at[96];
          arg_text(o, at, sizeof at);
          fprintf(stderr, "deform %s: %s needs a value (%s %s)\n", spec->name, o->name, o->name, at);
          return 2;
        }
        v = argv[++i];
      }
      if (take(spec->name, o, v)) return 2;
      continue;
    }
    if (a[0] == '-' && a[1]) {
      fprintf(stderr, "deform %s: unknown option '%s'\n", spec->name, a);
      cli_help(stderr, spec);
      return 2;
    }
    if (nargs == spec->max_args) {
      if (spec->max_args == 0)
        fprintf(stderr, "deform %s: takes no arguments besides options ('%s')\n", spec->name, a);
      else if (spec->max_args == 1)
        fprintf(stderr, "deform %s: one %s at a time ('%s' and '%s')\n", spec->name, spec->arg_what, spec->args[0], a);
      else
        fprintf(stderr, "deform %s: at most %u %ss ('%s' is one too many)\n", spec->name, spec->max_args,
                spec->arg_what, a);
      return 2;
    }
    spec->args[nargs++] = a;
  }
  if (nargs < spec->min_args) {
    cli_help(stderr, spec);
    return 2;
  }
  common->options.backend = (df_backend)cv.backend;
  if (cv.device) common->options.device = cv.device;
  if (cv.check) common->options.flags |= DF_CONTEXT_CHECK;
  if (cv.quiet) common->quiet = 1, common->options.flags |= DF_CONTEXT_QUIET;
  if (cv.outside) cli_allow_outside_paths();
  return CLI_GO;
}

/* One option's lines: name, argument and help, the default at the end. */
static void help_lines(FILE *f, const cli_opt *o) {
  char head[128], at[96];
  arg_text(o, at, sizeof at);
  snprintf(head, sizeof head, "%s%s%s%s%s", o->name, o->alias ? ", " : "", o->alias ? o->alias : "", *at ? " " : "",
           at);
  const int width = 24;
  const char *h = o->help ? o->help : "";
  if ((int)strlen(head) > width)
    fprintf(f, "  %s\n  %-*s  ", head, width, "");
  else
    fprintf(f, "  %-*s  ", width, head);
  char text[512];
  snprintf(text, sizeof text, "%s%s%s%s", h, o->def ? (*h ? " (default " : "(default ") : "", o->def ? o->def : "",
           o->def ? ")" : "");
  for (const char *p = text; *p; ++p) {
    fputc(*p, f);
    if (*p == '\n') fprintf(f, "  %-*s  ", width, "");
  }
  fputc('\n', f);
}

void cli_help(FILE *f, const cli_spec *spec) {
  fprintf(f, "usage: deform %s %s\n", spec->name, spec->synopsis);
  if (spec->about) fputs(spec->about, f);
  if (spec->opts && spec->opts->name) {
    fprintf(f, "options:\n");
    for (const cli_opt *o = spec->opts; o->name; ++o) help_lines(f, o);
  }
  common_values cv = {0};
  cli_opt ct[8];
  if (common_table(spec->common, &cv, ct)) {
    fprintf(f, "common options:\n");
    for (const cli_opt *o = ct; o->name; ++o) help_lines(f, o);
  }
  fprintf(f, "  %-24s  this text\n", "--help, -h");
  if (spec->footer) fputs(spec->footer, f);
}
