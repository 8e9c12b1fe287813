/* What `ftsmc export` writes about one law into the generated law_config.c (private to the library): its
 * sizes, gains, the arm's joints and limits, how its states start and the bounds they are held in, and the
 * nominal model it was exported for. Read by runtime.cpp; never part of the public header. */
#ifndef FTSMC_LAW_CONFIG_H
#define FTSMC_LAW_CONFIG_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

struct ftsmc_law_config {
  const char* describe;  /* the manifest's law, gains, arm and model hash, as JSON */
  const char* kind;
  int64_t nv, nq, n_states;
  int64_t np;       /* the kernel's parameter vector p: the fields, the values derived from them, the joint values */
  int64_t n_fields; /* the parameter fields, by name, at the start of p */
  int64_t accel;    /* 1: the kernel gives an acceleration (tau = rnea0(q, q', a)); 0: a torque */
  int64_t n_terms;
  const int64_t* terms; /* the nominal terms the kernel reads (0 M, 1 C, 2 h, 3 g) */
  const double* p;
  const char* const* names; /* n_fields */
  const int64_t* settable;  /* n_fields: 1 if the field can be set after export (no value is derived from it) */
  const double* lo;         /* n_fields: its allowed range, [lo, hi] with the ends open where *_open */
  const double* hi;
  const int64_t* lo_open;
  const int64_t* hi_open;
  const double* effort;     /* nv: each joint's effort limit [N m] (inf: none) */
  const double* x_lo;       /* n_states: the bounds the law declares for its states */
  const double* x_hi;
  /* n_states rows of 1 + 1 + 5 nv: x_c(t0) = c + a_t t0 + A_q q0 + A_dq dq0 + A_qd qd0 + A_dqd dqd0 + A_ddqd ddqd0
     (the law's initial state, affine in the start, found and checked at export) */
  const double* x0;
  const int64_t* vidx;      /* nv: the joint maps of a model with continuous joints (nq > nv) */
  const int64_t* qidx;
  const uint8_t* cont;
  uint64_t model_hash;      /* FNV-1a 64 of model_text */
  const char* model_text;   /* the nominal model, Pinocchio's text serialization (model.txt) */
  double period;            /* the exported control period [s] (the first step's rate limit) */
  double rate_limit;        /* the torque-rate limit [N m/s] per joint (0: none) */
};

extern const struct ftsmc_law_config ftsmc_law_cfg;

/* the law's kernel behind numba's C ABI (ftsmc.controllers.base._entry), compiled from its LLVM IR */
int32_t ftsmc_law_kernel(double t, double* y, double* r, double* p, double* m, double* out, int64_t nv, int64_t ny,
                         int64_t np, int64_t nm);

#ifdef __cplusplus
}
#endif

#endif
