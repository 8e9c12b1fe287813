/* count_alloc.c: a counting shim of the C heap, preloaded (LD_PRELOAD) into tests/data/export/law_driver.c:
 * every malloc, calloc, realloc, aligned allocation and free counts one call, then goes to glibc's own
 * (__libc_* entry points: no dlsym, which itself may allocate). ftsmc_test_alloc_calls() reads the count. */
#define _GNU_SOURCE
#include <stddef.h>

extern void* __libc_malloc(size_t);
extern void* __libc_calloc(size_t, size_t);
extern void* __libc_realloc(void*, size_t);
extern void* __libc_memalign(size_t, size_t);
extern void __libc_free(void*);

static volatile long calls = 0;

long ftsmc_test_alloc_calls(void) { return calls; }

void* malloc(size_t n) {
  ++calls;
  return __libc_malloc(n);
}
void* calloc(size_t a, size_t b) {
  ++calls;
  return __libc_calloc(a, b);
}
void* realloc(void* p, size_t n) {
  ++calls;
  return __libc_realloc(p, n);
}
void free(void* p) {
  if (p) ++calls;
  __libc_free(p);
}
void* memalign(size_t a, size_t n) {
  ++calls;
  return __libc_memalign(a, n);
}
int posix_memalign(void** out, size_t a, size_t n) {
  ++calls;
  void* p = __libc_memalign(a, n);
  if (!p) return 12;
  *out = p;
  return 0;
}
void* aligned_alloc(size_t a, size_t n) {
  ++calls;
  return __libc_memalign(a, n);
}
