/* deform devices: list OpenCL platforms/devices and the default choice. */
#include "dfcl.h"
#include "cli.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

int cli_devices(int argc, char **argv) {
  cli_common common = {0};
  const cli_spec spec = {.name = "devices",
                         .synopsis = "[options]",
                         .about =
                             "Lists every OpenCL platform and device with its index P:D, and marks with '*'\n"
                             "the one libdeform would use (DF_DEVICE or --device, else the first GPU, else\n"
                             "the first CPU).\n",
                         .common = CLI_COMMON_DEVICE};
  const int pr = cli_parse(&spec, argc, argv, &common);
  if (pr != CLI_GO) return pr;
  const char *spec_text = common.options.device ? common.options.device : getenv("DF_DEVICE");
  unsigned n = dfcl_list_devices(NULL, 0);
  if (n == 0) {
    printf(
        "no OpenCL platform or device found (install pocl-opencl-icd for the CPU); "
        "the reference backend will be used\n");
    return 0;
  }
  dfcl_device_desc *all = calloc(n, sizeof *all);
  if (!all) return 1;
  n = dfcl_list_devices(all, n);
  dfcl_device_desc chosen;
  char err[512];
  cl_int rc = dfcl_select_device(spec_text, &chosen, err, sizeof err);
  for (unsigned i = 0; i < n; ++i) {
    const dfcl_device_desc *d = &all[i];
    int mark = rc == CL_SUCCESS && d->device == chosen.device;
    printf("%c %u:%u  %-4s %s | %s | %s | %u CU, %.1f GiB%s\n", mark ? '*' : ' ', d->platform_index, d->device_index,
           (d->type & CL_DEVICE_TYPE_GPU)   ? "GPU"
           : (d->type & CL_DEVICE_TYPE_CPU) ? "CPU"
                                            : "ACC",
           d->platform_name, d->device_name, d->version, d->compute_units, (double)d->global_mem_bytes / (1 << 30),
           d->has_fp64 ? ", fp64" : "");
  }
  free(all);
  if (rc != CL_SUCCESS) {
    fprintf(stderr, "deform devices: %s\n", err);
    return 3;
  }
  return 0;
}
