/* The `deform` command: a table of commands, each in a file of its own
 * under cli/, their options parsed by cli/args.c. Exit status: 0 success,
 * 1 bad input, 2 usage, 3 device (OpenCL) failure (docs/cli.md). */
#include "cli.h"

#include <stdio.h>
#include <string.h>

typedef struct command {
  const char *name;
  const char *summary; /* a line or two for `deform --help` */
  int (*run)(int argc, char **argv);
} command;

static const command commands[] = {
    {"demo",
     "skin a procedural cylinder rig with LBS, DQS and CoR, check against the reference,\n"
     "write OBJ frames and print a report",
     cli_demo},
    {"devices", "list OpenCL platforms and devices and say which one would be chosen", cli_devices},
    {"info",
     "what a mesh (OBJ, OFF, PLY, STL) or glTF file holds: topology report, or\n"
     "meshes, skins, morph targets, animations and validation warnings",
     cli_info},
    {"skin", "pose a glTF asset (morph targets, LBS / DQS / CoR skinning) at a time or frames", cli_skin},
    {"arap", "as-rigid-as-possible editing of a mesh by a handles file", cli_arap},
    {"laplacian", "Laplacian surface editing (naive or rotation-invariant) by a handles file", cli_laplacian},
    {"interpolate", "as-rigid-as-possible interpolation of two poses (2D triangles, 3D tets)", cli_interpolate},
    {"rbf", "radial basis function interpolation: fit points, evaluate queries (text files)", cli_rbf},
    {"morph", "apply blendshape weights (glTF morph targets or target meshes)", cli_morph},
    {"ffd", "free-form deformation by a lattice (Bernstein or B-spline); make a rest lattice", cli_ffd},
    {"cage", "cage-based deformation (mean value, barycentric, Wachspress, discrete harmonic)", cli_cage},
    {"weights", "skinning weights for a bare mesh from a skeleton or point handles; a skinned glTF",
     cli_weights},
    {"psd", "pose-space deformation: correctives from morph targets, example poses from a file", cli_psd},
    {"face-fit", "fit a facial rig's identity and expression weights to tracked points", cli_face_fit},
    {"fit-skin", "fit bones and skinning weights to example meshes (SSDR); a skinned, animated glTF",
     cli_fit_skin},
    {"bake", "bake a manifest of jobs x frames to files, by shard or chunk, resumable", cli_bake},
    {"smpl", "pose an SMPL-style body model (.dfbody or the synthetic one) at a shape and pose", cli_smpl},
};

static void usage(FILE *f) {
  fprintf(f, "usage: deform COMMAND [OPTIONS]\n\ncommands:\n");
  for (size_t i = 0; i < sizeof commands / sizeof commands[0]; ++i) {
    fprintf(f, "  %-11s  ", commands[i].name);
    for (const char *p = commands[i].summary; *p; ++p) {
      fputc(*p, f);
      if (*p == '\n') fprintf(f, "  %-11s  ", "");
    }
    fputc('\n', f);
  }
  fprintf(f,
          "  %-11s  print the library version\n"
          "\n"
          "common options: --backend auto|opencl|reference, --device P:D|NAME, --check, --quiet,\n"
          "                --allow-outside-paths (a glTF's external files may lie outside its folder)\n"
          "environment: DF_BACKEND, DF_DEVICE, DF_CHECK=1, DF_KERNEL_DIR\n"
          "'deform COMMAND --help' lists a command's options and their defaults.\n",
          "version");
}

int main(int argc, char **argv) {
  if (argc < 2) {
    usage(stderr);
    return 2;
  }
  const char *cmd = argv[1];
  if (strcmp(cmd, "--help") == 0 || strcmp(cmd, "-h") == 0 || strcmp(cmd, "help") == 0) {
    usage(stdout);
    return 0;
  }
  if (strcmp(cmd, "version") == 0 || strcmp(cmd, "--version") == 0) {
    printf("libdeform %d.%d.%d\n", DF_VERSION_MAJOR, DF_VERSION_MINOR, DF_VERSION_PATCH);
    return 0;
  }
  for (size_t i = 0; i < sizeof commands / sizeof commands[0]; ++i)
    if (strcmp(cmd, commands[i].name) == 0) return commands[i].run(argc - 1, argv + 1);
  fprintf(stderr, "deform: unknown command '%s'\n", cmd);
  usage(stderr);
  return 2;
}
