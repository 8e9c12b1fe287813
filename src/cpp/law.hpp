// The law as one stage, in one home: what the closed loop (loop.cpp) and an exported law's library
// (export/runtime.cpp) both do to evaluate a compiled law at one instant: the Pinocchio configuration of
// the joint angles, the nominal model terms the law declares, the kernel behind numba's C ABI, and the
// nominal RNEA of an acceleration-form law. Header-only; Pinocchio's C++ API, no Python.
#pragma once

#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/rnea.hpp>

#include <cmath>
#include <cstdint>
#include <cstring>

namespace ftsmc_law_core {

// A law's kernel kernel(t, y, r, p, m, out) behind numba's public C ABI: a @cfunc of signature
// int32(float64 t, float64* y, float64* r, float64* p, float64* m, float64* out, int64 nv, int64 ny,
// int64 np, int64 nm) (ftsmc.controllers.base._entry); 0 is success, 1 that the kernel raised.
using Kernel = int32_t (*)(double t, double* y, double* r, double* p, double* m, double* out, int64_t nv, int64_t ny,
                           int64_t np, int64_t nm);

inline int32_t call_kernel(Kernel k, double t, double* y, int64_t ny, double* r, int64_t nv, double* p, int64_t np,
                           double* m, int64_t nm, double* out) {
  return k(t, y, r, p, m, out, nv, ny, np, nm) == 0 ? 0 : 1;
}

// the model terms a law may declare (ftsmc.controllers.base.MODEL_TERMS), as ftsmc._compiled's codes
enum Term : int64_t { TERM_M = 0, TERM_C = 1, TERM_H = 2, TERM_G = 3 };

// the number of doubles the terms take (nv·nv for M and C, nv for h and g)
inline int64_t terms_size(const int64_t* terms, size_t n_terms, int64_t nv) {
  int64_t nm = 0;
  for (size_t k = 0; k < n_terms; ++k) nm += (terms[k] == TERM_M || terms[k] == TERM_C) ? nv * nv : nv;
  return nm;
}

// Pinocchio's configuration of joint angles q (cos, sin for a continuous joint): q itself when nq == nv,
// else Qc filled by the joint maps (velocity index, configuration index, continuous?)
inline const double* configuration(int64_t nv, int64_t nq, const int64_t* vidx, const int64_t* qidx,
                                   const uint8_t* cont, const double* q, double* Qc) {
  if (nq == nv) return q;
  for (int64_t k = 0; k < nv; ++k) {
    const double a = q[vidx[k]];
    if (cont[k]) {
      Qc[qidx[k]] = std::cos(a);
      Qc[qidx[k] + 1] = std::sin(a);
    } else {
      Qc[qidx[k]] = a;
    }
  }
  return Qc;
}

// the declared nominal terms at configuration Q, velocity v into m, flattened row-major in their order
inline void model_terms(const pinocchio::Model& model, pinocchio::Data& data, const int64_t* terms, size_t n_terms,
                        const double* Q, const double* v, double* m) {
  using CVecMap = Eigen::Map<const Eigen::VectorXd>;
  const int64_t n = model.nv;
  CVecMap qm(Q, model.nq), vm(v, n);
  for (size_t k = 0; k < n_terms; ++k) {
    const int64_t term = terms[k];
    if (term == TERM_M) {
      pinocchio::crba(model, data, qm, pinocchio::Convention::LOCAL);
      for (int64_t i = 0; i < n; ++i)
        for (int64_t j = i; j < n; ++j) {
          m[i * n + j] = data.M(i, j);
          m[j * n + i] = data.M(i, j);
        }
      m += n * n;
    } else if (term == TERM_C) {
      pinocchio::computeCoriolisMatrix(model, data, qm, vm);
      for (int64_t i = 0; i < n; ++i)
        for (int64_t j = 0; j < n; ++j) m[i * n + j] = data.C(i, j);
      m += n * n;
    } else if (term == TERM_H) {
      pinocchio::nonLinearEffects(model, data, qm, vm);
      for (int64_t i = 0; i < n; ++i) m[i] = data.nle[i];
      m += n;
    } else {
      pinocchio::computeGeneralizedGravity(model, data, qm);
      for (int64_t i = 0; i < n; ++i) m[i] = data.g[i];
      m += n;
    }
  }
}

// A compiled law as evaluate() calls it: its kernel (numba's C ABI), its form (an acceleration-form law's output
// goes through the nominal RNEA), the model terms it declares, and the sizes of its parameters and of the terms
struct LawSpec {
  Kernel kernel;
  bool accel;
  const int64_t* terms;
  size_t n_terms;
  int64_t np, nm;
};

// where a law is evaluated: the instant t, Pinocchio's configuration Q of the angles, the state y = [q, q̇, x_c] of
// ny values, the reference r = [qd; q̇d; q̈d] and the parameters p
struct LawInputs {
  double t;
  const double* Q;
  const double* y;
  int64_t ny;
  const double* r;
  const double* p;
};

// a law's working memory: the model terms m, and the kernel's copies ky, kr, kp of y, r, p (what the kernel
// writes into them stays there)
struct LawScratch {
  double *m, *ky, *kr, *kp;
};

// The law at one instant: out = [u, s, ẋ_c] from the kernel at at.y = [q, q̇, x_c] (at.ny values), at.r =
// [qd; q̇d; q̈d] (3 nv) and at.p (law.np), its terms in w.m (law.nm, scratch); then tau = u (torque form) or tau =
// rnea0(q, q̇, u) (acceleration form, nominal Data's tau). The kernel gets copies of y, r and p (w.ky,
// w.kr, w.kp: ny, 3 nv, np doubles of scratch), so that a kernel writing into its inputs changes none of the
// caller's. Returns 1 if the kernel raised (tau untouched), 0 otherwise. Q is the configuration of y's q.
inline int32_t evaluate(const LawSpec& law, const pinocchio::Model& nominal, pinocchio::Data& data,
                        const LawInputs& at, const LawScratch& w, double* out, double* tau) {
  const int64_t nv = nominal.nv;
  if (law.n_terms) model_terms(nominal, data, law.terms, law.n_terms, at.Q, at.y + nv, w.m);
  std::memcpy(w.ky, at.y, static_cast<size_t>(at.ny) * sizeof(double));
  std::memcpy(w.kr, at.r, static_cast<size_t>(3 * nv) * sizeof(double));
  if (law.np) std::memcpy(w.kp, at.p, static_cast<size_t>(law.np) * sizeof(double));
  if (call_kernel(law.kernel, at.t, w.ky, at.ny, w.kr, nv, law.np ? w.kp : w.kr, law.np, w.m, law.nm, out) != 0)
    return 1;
  if (law.accel) {
    using CVecMap = Eigen::Map<const Eigen::VectorXd>;
    pinocchio::rnea(nominal, data, CVecMap(at.Q, nominal.nq), CVecMap(at.y + nv, nv), CVecMap(out, nv));
    for (int64_t i = 0; i < nv; ++i) tau[i] = data.tau[i];
  } else {
    for (int64_t i = 0; i < nv; ++i) tau[i] = out[i];
  }
  return 0;
}

}  // namespace ftsmc_law_core
