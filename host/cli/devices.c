/* deform devices: list OpenCL platforms/devices and the default choice. */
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
  uint32_t n = 0;
  df_device_list(NULL, NULL, 0, &n);
  if (n == 0) {
    printf(
        "no OpenCL platform or device found (install pocl-opencl-icd for the CPU); "
        "the reference backend will be used\n");
    return 0;
  }
  df_device_info *all = calloc(n, sizeof *all);
  if (!all) return 1;
  df_status st = df_device_list(common.options.device, all, n, &n);
  for (uint32_t i = 0; i < n; ++i) {
    const df_device_info *d = &all[i];
    printf("%c %u:%u  %-4s %s | %s | %s | %u CU, %.1f GiB%s\n", d->chosen ? '*' : ' ', d->platform, d->device,
           d->gpu ? "GPU" : d->cpu ? "CPU" : "ACC", d->platform_name, d->name, d->version, d->compute_units,
           (double)d->global_mem_bytes / (1 << 30), d->fp64 ? ", fp64" : "");
  }
  free(all);
  if (st) {
    fprintf(stderr, "deform devices: %s\n", df_last_error(NULL));
    return 3;
  }
  return 0;
}
