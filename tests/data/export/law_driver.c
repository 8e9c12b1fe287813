/* law_driver.c: an exported law called from C alone (tests/test_export.py builds it; no Python in its process).
 *
 *   law_driver eval MODEL IN OUT   IN: doubles per row [t, y (2 nv + n_states), r (3 nv)]; OUT: ftsmc_law_eval's
 *                                  out = [tau, s, x_c'] per row (raw float64, native byte order)
 *   law_driver steps MODEL N       N calls of ftsmc_law_step at 1 kHz on a slow sine; prints one JSON line with
 *                                  the heap calls counted during them (when count_alloc.so is preloaded)
 */
#define _POSIX_C_SOURCE 199309L
#include "ftsmc_law.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* count_alloc.so's counter, when it is preloaded (LD_PRELOAD); absent otherwise */
extern long ftsmc_test_alloc_calls(void) __attribute__((weak));

static long allocs(void) { return ftsmc_test_alloc_calls ? ftsmc_test_alloc_calls() : -1; }

int main(int argc, char** argv) {
  if (argc < 4) {
    fprintf(stderr, "usage: law_driver eval MODEL IN OUT | steps MODEL N\n");
    return 2;
  }
  ftsmc_law* h = NULL;
  int st = ftsmc_law_create(argv[2], &h);
  if (st != FTSMC_LAW_OK) {
    fprintf(stderr, "create: %s\n", ftsmc_law_status_string(st));
    return 1;
  }
  int64_t nv, ns, np;
  ftsmc_law_sizes(h, &nv, &ns, &np);
  const int64_t ny = 2 * nv + ns, row = 1 + ny + 3 * nv;
  if (strcmp(argv[1], "eval") == 0 && argc == 5) {
    FILE* in = fopen(argv[3], "rb");
    FILE* out = fopen(argv[4], "wb");
    if (!in || !out) return 1;
    double* buf = malloc(sizeof(double) * (size_t)(row + ny));
    long rows = 0, bad = 0;
    while (fread(buf, sizeof(double), (size_t)row, in) == (size_t)row) {
      st = ftsmc_law_eval(h, buf[0], buf + 1, buf + 1 + ny, buf + row);
      if (st != FTSMC_LAW_OK) {
        ++bad;
        for (int64_t i = 0; i < ny; ++i) buf[row + i] = NAN;
      }
      fwrite(buf + row, sizeof(double), (size_t)ny, out);
      ++rows;
    }
    fclose(in);
    fclose(out);
    free(buf);
    printf("{\"rows\": %ld, \"errors\": %ld}\n", rows, bad);
  } else if (strcmp(argv[1], "steps") == 0) {
    const long n = atol(argv[3]);
    double* b = calloc((size_t)(6 * nv), sizeof(double));
    double *q = b, *dq = b + nv, *qd = b + 2 * nv, *dqd = b + 3 * nv, *ddqd = b + 4 * nv, *tau = b + 5 * nv;
    long errors = 0;
    const long before = allocs();
    for (long k = 0; k < n; ++k) {
      const double t = 1e-3 * (double)k;
      for (int64_t i = 0; i < nv; ++i) {
        qd[i] = 0.3 * sin(t);
        dqd[i] = 0.3 * cos(t);
        ddqd[i] = -0.3 * sin(t);
        q[i] = qd[i] + 0.02 * cos(3.0 * t);
        dq[i] = dqd[i];
      }
      if (ftsmc_law_step(h, t, q, dq, qd, dqd, ddqd, tau) != FTSMC_LAW_OK) ++errors;
    }
    const long after = allocs();
    printf("{\"steps\": %ld, \"errors\": %ld, \"alloc_calls\": %ld, \"counted\": %d, \"tau0\": %.17g}\n", n, errors,
           after - before, before >= 0, tau[0]);
    free(b);
  } else {
    fprintf(stderr, "usage: law_driver eval MODEL IN OUT | steps MODEL N\n");
    return 2;
  }
  ftsmc_law_destroy(h);
  return 0;
}
