// Helpers shared by the C++ shims (C++17, host/io/ only).
#ifndef LIBDEFORM_IO_SHIM_H
#define LIBDEFORM_IO_SHIM_H

#include <cstdarg>
#include <cstddef>
#include <cstdio>

namespace dfio {

// printf into the caller's message buffer (ignored when err is NULL).
inline void set_err(char *err, size_t n, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;
inline void set_err(char *err, size_t n, const char *fmt, ...) {
  if (!err || n == 0) return;
  va_list ap;
  va_start(ap, fmt);
  std::vsnprintf(err, n, fmt, ap);
  va_end(ap);
}

}  // namespace dfio

#endif
