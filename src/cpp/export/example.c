/* example.c: the exported law in a fixed-rate loop, as a robot's torque callback would call it.
 *
 * Written by `ftsmc export` beside the library (ftsmc's tests build and run it). It creates the law from
 * the export's model.txt, then for N steps at the exported period calls ftsmc_law_step with a state and a
 * reference (here no robot: a slow sine per joint as the reference and, as the "measured" state, the reference
 * with an error that decays from 0.01 rad in 50 ms, as a tracking arm's would), times every call, and prints the law's description, the errors and safety flags seen, the
 * last torque and the per-call latency (p50, p99, p99.9, max) in µs as one JSON line.
 *
 *   cc example.c -I ../include -L ../lib -lftsmc_law -Wl,-rpath,"$PWD/../lib" -lm -o example
 *   ./example ../model.txt [steps] [period_s] [paced]
 *
 * Back to back by default (the latency of each call); with "paced" as the fourth argument each step starts at
 * its period's deadline (clock_nanosleep to an absolute time, as a real-time loop waits for its tick) and the
 * steps that started late (a deadline missed by more than a period) are counted as overruns.
 *
 * A real loop passes the robot's measured q, q' and sends the torque to the robot; it calls
 * ftsmc_law_step once per period from its real-time thread (no allocation happens there) and sends tau.
 */
#define _POSIX_C_SOURCE 200112L
#include "ftsmc_law.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

static double now_us(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec * 1e6 + (double)ts.tv_nsec * 1e-3;
}

static int cmp(const void* a, const void* b) {
  const double x = *(const double*)a, y = *(const double*)b;
  return (x > y) - (x < y);
}

int main(int argc, char** argv) {
  const char* model = argc > 1 ? argv[1] : "model.txt";
  const long steps = argc > 2 ? atol(argv[2]) : 10000;
  const double period = argc > 3 ? atof(argv[3]) : 1e-3;
  const int paced = argc > 4 && strcmp(argv[4], "paced") == 0;
  if (steps < 1 || !(period > 0.0) || (argc > 4 && !paced)) {
    fprintf(stderr, "usage: %s MODEL.txt [steps >= 1] [period_s > 0] [paced]\n", argv[0]);
    return 2;
  }
  if (ftsmc_law_abi_version() != FTSMC_LAW_ABI_VERSION) {
    fprintf(stderr, "library ABI %d, header ABI %d\n", ftsmc_law_abi_version(), FTSMC_LAW_ABI_VERSION);
    return 2;
  }
  ftsmc_law* law = NULL;
  int st = ftsmc_law_create(model, &law);
  if (st != FTSMC_LAW_OK) {
    fprintf(stderr, "ftsmc_law_create(%s): %s\n", model, ftsmc_law_status_string(st));
    return 1;
  }
  int64_t nv = 0, ns = 0, np = 0;
  ftsmc_law_sizes(law, &nv, &ns, &np);
  /* every buffer before the loop: the loop itself allocates nothing */
  double* buf = calloc((size_t)(8 * nv), sizeof(double));
  double* lat = calloc((size_t)steps, sizeof(double));
  if (!buf || !lat) return 1;
  double *q = buf, *dq = buf + nv, *qd = buf + 2 * nv, *dqd = buf + 3 * nv, *ddqd = buf + 4 * nv, *tau = buf + 5 * nv;
  int flags_seen = 0, errors = 0;
  long overruns = 0;
  struct timespec tick;
  clock_gettime(CLOCK_MONOTONIC, &tick);
  const long period_ns = (long)(period * 1e9);
  for (long k = 0; k < steps; ++k) {
    const double t = k * period;
    if (paced) { /* wait for this step's deadline; a deadline already past by a period is an overrun */
      tick.tv_nsec += period_ns;
      while (tick.tv_nsec >= 1000000000L) {
        tick.tv_nsec -= 1000000000L;
        tick.tv_sec += 1;
      }
      struct timespec now;
      clock_gettime(CLOCK_MONOTONIC, &now);
      const double late_ns = (double)(now.tv_sec - tick.tv_sec) * 1e9 + (double)(now.tv_nsec - tick.tv_nsec);
      if (late_ns > (double)period_ns) ++overruns;
      clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &tick, NULL);
    }
    for (int64_t i = 0; i < nv; ++i) {
      const double w = 0.5 + 0.1 * (double)i;
      qd[i] = 0.2 * sin(w * t);
      dqd[i] = 0.2 * w * cos(w * t);
      ddqd[i] = -0.2 * w * w * sin(w * t);
      /* the "measurement": a real loop reads the robot's encoders here. With no robot the loop is open, so the
       * state is made to converge as a tracking arm's would: 0.01 rad off the reference at first, the error
       * decaying with a 50 ms time constant (a state held 0.01 rad off for ever would wind the law's
       * adaptive gains up until every joint sat at its effort limit) */
      const double e = 0.01 * exp(-t / 0.05);
      q[i] = qd[i] + e;
      dq[i] = dqd[i] - e / 0.05;
    }
    const double t0 = now_us();
    st = ftsmc_law_step(law, t, q, dq, qd, dqd, ddqd, tau);
    lat[k] = now_us() - t0;
    if (st != FTSMC_LAW_OK) ++errors;
    flags_seen |= ftsmc_law_flags(law);
  }
  qsort(lat, (size_t)steps, sizeof(double), cmp);
#define PCT(p) lat[(size_t)((double)(steps - 1) * (p))]
  printf("{\"law\": %s, \"state\": \"the reference, 0.01 rad off at first, the error decaying in 50 ms (no robot)\", "
         "\"steps\": %ld, \"paced\": %s, \"overruns\": %ld, \"errors\": %d, \"flags_seen\": %d, "
         "\"tau_last\": [",
         ftsmc_law_describe(), steps, paced ? "true" : "false", overruns, errors, flags_seen);
  for (int64_t i = 0; i < nv; ++i) printf("%s%.17g", i ? ", " : "", tau[i]);
  printf("], \"latency_us\": {\"p50\": %.4f, \"p99\": %.4f, \"p999\": %.4f, \"max\": %.4f}}\n", PCT(0.5), PCT(0.99),
         PCT(0.999), lat[steps - 1]);
  ftsmc_law_destroy(law);
  free(lat);
  free(buf);
  return 0;
}
