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

// The law at one instant: out = [u, s, ẋ_c] from the kernel at y = [q, q̇, x_c] (ny values), r = [qd;
// q̇d; q̈d] (3 nv) and p (np), its terms in m (nm, scratch); then tau = u (torque form) or tau =
// rnea0(q, q̇, u) (acceleration form, nominal Data's tau). The kernel gets copies of y, r and p (ky, kr,
// kp: ny, 3 nv, np doubles of scratch), so that a kernel writing into its inputs changes none of the
// caller's. Returns 1 if the kernel raised (tau untouched), 0 otherwise. Q is the configuration of y's q.
inline int32_t evaluate(Kernel kernel, bool accel, const pinocchio::Model& nominal, pinocchio::Data& data,
                        const int64_t* terms, size_t n_terms, double t, const double* Q, const double* y, int64_t ny,
                        const double* r, const double* p, int64_t np, double* m, int64_t nm, double* ky, double* kr,
                        double* kp, double* out, double* tau) {
  const int64_t nv = nominal.nv;
  if (n_terms) model_terms(nominal, data, terms, n_terms, Q, y + nv, m);
  std::memcpy(ky, y, static_cast<size_t>(ny) * sizeof(double));
  std::memcpy(kr, r, static_cast<size_t>(3 * nv) * sizeof(double));
  if (np) std::memcpy(kp, p, static_cast<size_t>(np) * sizeof(double));
  if (call_kernel(kernel, t, ky, ny, kr, nv, np ? kp : kr, np, m, nm, out) != 0) return 1;
  if (accel) {
    using CVecMap = Eigen::Map<const Eigen::VectorXd>;
    pinocchio::rnea(nominal, data, CVecMap(Q, nominal.nq), CVecMap(y + nv, nv), CVecMap(out, nv));
    for (int64_t i = 0; i < nv; ++i) tau[i] = data.tau[i];
  } else {
    for (int64_t i = 0; i < nv; ++i) tau[i] = out[i];
  }
  return 0;
}

}  // namespace ftsmc_law_core
