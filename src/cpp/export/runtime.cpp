// The C ABI of an exported law (ftsmc_law.h): built once with ftsmc (a static library, position
// independent) and linked by `ftsmc export` with the law's kernel object (its numba code as native code)
// and its generated law_config.c into one shared library. The law at one instant is law.hpp's
// evaluate(), the code ftsmc's closed loop runs; this file adds the handle, the states integrated at the
// call's period, and the safety layer. Every buffer is allocated in ftsmc_law_create.
#include "ftsmc_law.h"
#include "law_config.h"  // beside this file and the public header (src/cpp/export/)

#include <pinocchio/multibody.hpp>
#include <pinocchio/serialization.hpp>

#include "../law.hpp"

#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <limits>
#include <mutex>
#include <new>
#include <sstream>
#include <string>
#include <unordered_set>
#include <vector>

namespace {

// The handles ftsmc_law_create made and ftsmc_law_destroy has not freed yet: a destroy of anything else (a
// handle destroyed already, a pointer never made here) frees nothing. Create and destroy only, never the
// real-time calls, take the lock.
std::mutex live_mutex;
std::unordered_set<const void*>& live() {
  static std::unordered_set<const void*> set;
  return set;
}

const ftsmc_law_config& C = ftsmc_law_cfg;

uint64_t fnv1a(const std::string& s) {
  uint64_t h = 1469598103934665603ULL;
  for (unsigned char c : s) {
    h ^= c;
    h *= 1099511628211ULL;
  }
  return h;
}

bool finite(const double* x, int64_t n) {
  for (int64_t i = 0; i < n; ++i)
    if (!std::isfinite(x[i])) return false;
  return true;
}

// x_c(t0)[k] = c + a_t t0 + A_q q0 + A_dq dq0 + A_qd qd0 + A_dqd dqd0 + A_ddqd ddqd0 (law_config.h)
double start_state(int64_t k, double t0, const double* const parts[5]) {
  const int64_t nv = C.nv;
  const double* a = C.x0 + k * (2 + 5 * nv);
  double x = a[0] + a[1] * t0;
  for (int j = 0; j < 5; ++j)
    for (int64_t i = 0; i < nv; ++i) x += a[2 + j * nv + i] * parts[j][i];
  return x;
}

int64_t field(const char* name) {
  if (!name) return -1;
  for (int64_t i = 0; i < C.n_fields; ++i)
    if (std::strcmp(C.names[i], name) == 0) return i;
  return -1;
}

}  // namespace

struct ftsmc_law {
  pinocchio::Model model;
  pinocchio::Data data;
  int64_t nv, ny, nm;
  std::vector<double> p, y, r, out, m, ky, kr, kp, Qc, tau, tau_last, xdot, xhold, s;
  bool started = false;    // the states are set (started by a step, or by ftsmc_law_set_state)
  bool have_time = false;  // t_last and xdot are a step's (the next step advances the states over t - t_last)
  double t_last = 0.0, rate = 0.0;
  int flags = 0;

  explicit ftsmc_law(const pinocchio::Model& mdl)
      : model(mdl), data(mdl), nv(C.nv), ny(2 * C.nv + C.n_states),
        nm(ftsmc_law_core::terms_size(C.terms, static_cast<size_t>(C.n_terms), C.nv)), p(C.p, C.p + C.np),
        y(ny, 0.0), r(3 * nv, 0.0), out(ny, 0.0), m(std::max<int64_t>(nm, 1), 0.0), ky(ny), kr(3 * nv),
        kp(std::max<int64_t>(C.np, 1)), Qc(std::max<int64_t>(C.nq, 1)), tau(nv, 0.0), tau_last(nv, 0.0),
        xdot(std::max<int64_t>(C.n_states, 1), 0.0),
        xhold(std::max<int64_t>(C.n_states, 1), 0.0), s(nv, 0.0), rate(C.rate_limit) {}

  // the law at y, r into out (= [u, s, x_c']) and tau; 1 if the kernel raised
  int32_t law(double t, const double* yy, const double* rr, double* o, double* t_out) {
    const double* Q = ftsmc_law_core::configuration(nv, C.nq, C.vidx, C.qidx, C.cont, yy, Qc.data());
    const ftsmc_law_core::LawSpec spec{reinterpret_cast<ftsmc_law_core::Kernel>(&ftsmc_law_kernel), C.accel != 0,
                                       C.terms, static_cast<size_t>(C.n_terms), C.np, nm};
    return ftsmc_law_core::evaluate(spec, model, data, {t, Q, yy, ny, rr, p.data()},
                                    {m.data(), ky.data(), kr.data(), kp.data()}, o, t_out);
  }
};

extern "C" {

int ftsmc_law_abi_version(void) { return FTSMC_LAW_ABI_VERSION; }

const char* ftsmc_law_describe(void) { return C.describe; }

const char* ftsmc_law_status_string(int status) {
  switch (status) {
    case FTSMC_LAW_OK: return "ok";
    case FTSMC_LAW_E_ARGUMENT: return "bad argument (a null pointer, a size or a value out of its range)";
    case FTSMC_LAW_E_MODEL: return "the model file is missing, unreadable or not the arm the law was exported for";
    case FTSMC_LAW_E_MEMORY: return "out of memory in create";
    case FTSMC_LAW_E_INPUT_NONFINITE: return "a non-finite input (the safe torque was written)";
    case FTSMC_LAW_E_TIME: return "t did not increase since the last step (the safe torque was written)";
    case FTSMC_LAW_E_KERNEL: return "the law's code raised";
    case FTSMC_LAW_E_OUTPUT_NONFINITE: return "the law gave a non-finite torque or state rate (the safe torque was written)";
    case FTSMC_LAW_E_PARAMETER: return "unknown parameter, not settable after export, or out of its range";
    default: return "unknown status";
  }
}

int ftsmc_law_create(const char* model_path, ftsmc_law** out) {
  if (!out) return FTSMC_LAW_E_ARGUMENT;
  *out = nullptr;
  std::string text;
  if (model_path) {
    std::ifstream f(model_path, std::ios::binary);
    if (!f) return FTSMC_LAW_E_MODEL;
    std::ostringstream ss;
    ss << f.rdbuf();
    text = ss.str();
  } else {
    text = C.model_text;
  }
  if (fnv1a(text) != C.model_hash) return FTSMC_LAW_E_MODEL;
  try {
    pinocchio::Model mdl;
    mdl.loadFromString(text);
    if (mdl.nv != C.nv || mdl.nq != C.nq) return FTSMC_LAW_E_MODEL;
    ftsmc_law* h = new ftsmc_law(mdl);
    {
      std::lock_guard<std::mutex> lock(live_mutex);
      live().insert(h);
    }
    *out = h;
  } catch (const std::bad_alloc&) {
    return FTSMC_LAW_E_MEMORY;
  } catch (...) {
    return FTSMC_LAW_E_MODEL;
  }
  return FTSMC_LAW_OK;
}

void ftsmc_law_destroy(ftsmc_law* h) {
  if (!h) return;
  {
    std::lock_guard<std::mutex> lock(live_mutex);
    if (live().erase(h) == 0) return;  // destroyed already, or not a handle of this library: nothing to free
  }
  delete h;
}

int ftsmc_law_sizes(const ftsmc_law* h, int64_t* nv, int64_t* n_states, int64_t* n_params) {
  if (!h) return FTSMC_LAW_E_ARGUMENT;
  if (nv) *nv = C.nv;
  if (n_states) *n_states = C.n_states;
  if (n_params) *n_params = C.n_fields;
  return FTSMC_LAW_OK;
}

int ftsmc_law_eval(ftsmc_law* h, double t, const double* y, const double* r, double* out) {
  if (!h || !y || !r || !out) return FTSMC_LAW_E_ARGUMENT;
  const int64_t nv = h->nv;
  if (h->law(t, y, r, h->out.data(), h->tau.data()) != 0) return FTSMC_LAW_E_KERNEL;
  for (int64_t i = 0; i < nv; ++i) out[i] = h->tau[i];
  for (int64_t i = nv; i < h->ny; ++i) out[i] = h->out[i];
  return FTSMC_LAW_OK;
}

int ftsmc_law_step(ftsmc_law* h, double t, const double* q, const double* dq, const double* qd, const double* dqd,
                   const double* ddqd, double* tau_out) {
  if (!h || !q || !dq || !qd || !dqd || !ddqd || !tau_out) return FTSMC_LAW_E_ARGUMENT;
  const int64_t nv = h->nv, ns = C.n_states, n2 = 2 * nv;
  auto safe = [&](int status) {
    for (int64_t i = 0; i < nv; ++i) tau_out[i] = h->tau_last[i];
    h->flags = FTSMC_LAW_SAFE_TORQUE;
    return status;
  };
  if (!std::isfinite(t) || !finite(q, nv) || !finite(dq, nv) || !finite(qd, nv) || !finite(dqd, nv) ||
      !finite(ddqd, nv))
    return safe(FTSMC_LAW_E_INPUT_NONFINITE);
  if (h->have_time && !(t > h->t_last)) return safe(FTSMC_LAW_E_TIME);
  double* y = h->y.data();
  double* r = h->r.data();
  std::memcpy(y, q, nv * sizeof(double));
  std::memcpy(y + nv, dq, nv * sizeof(double));
  std::memcpy(r, qd, nv * sizeof(double));
  std::memcpy(r + nv, dqd, nv * sizeof(double));
  std::memcpy(r + n2, ddqd, nv * sizeof(double));
  int flags = 0;
  const double dt = h->have_time ? t - h->t_last : C.period;
  // the states: started here from the inputs, or advanced over dt at the last step's rates, then held at
  // their bounds; the states before this step are kept in xhold until the law has succeeded
  double* xc = y + n2;
  double* xhold = h->xhold.data();
  for (int64_t k = 0; k < ns; ++k) {
    xhold[k] = xc[k];
    double x;
    if (!h->started) {
      const double* parts[5] = {q, dq, qd, dqd, ddqd};
      x = start_state(k, t, parts);
    } else if (h->have_time) {
      x = xc[k] + dt * h->xdot[k];
    } else {  // states set by the caller: taken as they are
      x = xc[k];
    }
    if (x < C.x_lo[k]) {
      x = C.x_lo[k];
      flags |= FTSMC_LAW_STATE_HELD;
    } else if (x > C.x_hi[k]) {
      x = C.x_hi[k];
      flags |= FTSMC_LAW_STATE_HELD;
    }
    xc[k] = x;
  }
  auto restore = [&]() {
    for (int64_t k = 0; k < ns; ++k) xc[k] = xhold[k];
  };
  if (h->law(t, y, r, h->out.data(), h->tau.data()) != 0) {
    restore();
    return safe(FTSMC_LAW_E_KERNEL);
  }
  if (!finite(h->tau.data(), nv) || !finite(h->out.data() + n2, ns)) {
    restore();
    return safe(FTSMC_LAW_E_OUTPUT_NONFINITE);
  }
  for (int64_t i = 0; i < nv; ++i) {
    double x = h->tau[i];
    const double lim = C.effort[i];
    if (x > lim) {
      x = lim;
      flags |= FTSMC_LAW_TORQUE_CLIPPED;
    } else if (x < -lim) {
      x = -lim;
      flags |= FTSMC_LAW_TORQUE_CLIPPED;
    }
    if (h->rate > 0.0) {
      const double d = h->rate * dt, prev = h->tau_last[i];
      if (x > prev + d) {
        x = prev + d;
        flags |= FTSMC_LAW_RATE_LIMITED;
      } else if (x < prev - d) {
        x = prev - d;
        flags |= FTSMC_LAW_RATE_LIMITED;
      }
    }
    tau_out[i] = x;
    h->tau_last[i] = x;
    h->s[i] = h->out[nv + i];
  }
  for (int64_t k = 0; k < ns; ++k) h->xdot[k] = h->out[n2 + k];
  h->started = true;
  h->have_time = true;
  h->t_last = t;
  h->flags = flags;
  return FTSMC_LAW_OK;
}

int ftsmc_law_initial_state(const ftsmc_law* h, double t0, const double* q0, const double* dq0, const double* qd0,
                            const double* dqd0, const double* ddqd0, double* x_c) {
  if (!h || !q0 || !dq0 || !qd0 || !dqd0 || !ddqd0 || (C.n_states && !x_c)) return FTSMC_LAW_E_ARGUMENT;
  const double* parts[5] = {q0, dq0, qd0, dqd0, ddqd0};
  for (int64_t k = 0; k < C.n_states; ++k) x_c[k] = start_state(k, t0, parts);
  return FTSMC_LAW_OK;
}

int ftsmc_law_flags(const ftsmc_law* h) { return h ? h->flags : 0; }

int ftsmc_law_reset(ftsmc_law* h) {
  if (!h) return FTSMC_LAW_E_ARGUMENT;
  h->started = false;
  h->have_time = false;
  h->t_last = 0.0;
  h->flags = 0;
  std::fill(h->tau_last.begin(), h->tau_last.end(), 0.0);
  std::fill(h->xdot.begin(), h->xdot.end(), 0.0);
  std::fill(h->s.begin(), h->s.end(), 0.0);
  return FTSMC_LAW_OK;
}

int ftsmc_law_get_state(const ftsmc_law* h, double* x_c, double* s) {
  if (!h) return FTSMC_LAW_E_ARGUMENT;
  if (x_c)
    for (int64_t k = 0; k < C.n_states; ++k) x_c[k] = h->y[2 * h->nv + k];
  if (s)
    for (int64_t i = 0; i < h->nv; ++i) s[i] = h->s[i];
  return FTSMC_LAW_OK;
}

int ftsmc_law_set_state(ftsmc_law* h, const double* x_c) {
  if (!h || (C.n_states && !x_c)) return FTSMC_LAW_E_ARGUMENT;
  for (int64_t k = 0; k < C.n_states; ++k)
    if (!(x_c[k] >= C.x_lo[k] && x_c[k] <= C.x_hi[k])) return FTSMC_LAW_E_ARGUMENT;
  for (int64_t k = 0; k < C.n_states; ++k) h->y[2 * h->nv + k] = x_c[k];
  // a start chosen by the caller: the next step evaluates the law at these states (advances nothing), at any t
  std::fill(h->xdot.begin(), h->xdot.end(), 0.0);
  h->started = true;
  h->have_time = false;
  return FTSMC_LAW_OK;
}

const char* ftsmc_law_param_name(int64_t index) {
  return (index >= 0 && index < C.n_fields) ? C.names[index] : nullptr;
}

int ftsmc_law_get_param(const ftsmc_law* h, const char* name, double* value) {
  const int64_t i = field(name);
  if (!h || !value) return FTSMC_LAW_E_ARGUMENT;
  if (i < 0) return FTSMC_LAW_E_PARAMETER;
  *value = h->p[i];
  return FTSMC_LAW_OK;
}

int ftsmc_law_set_param(ftsmc_law* h, const char* name, double value) {
  if (!h) return FTSMC_LAW_E_ARGUMENT;
  const int64_t i = field(name);
  if (i < 0 || !C.settable[i] || !std::isfinite(value)) return FTSMC_LAW_E_PARAMETER;
  const bool lo_ok = C.lo_open[i] ? value > C.lo[i] : value >= C.lo[i];
  const bool hi_ok = C.hi_open[i] ? value < C.hi[i] : value <= C.hi[i];
  if (!lo_ok || !hi_ok) return FTSMC_LAW_E_PARAMETER;
  h->p[i] = value;
  return FTSMC_LAW_OK;
}

int ftsmc_law_set_rate_limit(ftsmc_law* h, double rate) {
  if (!h || !(rate >= 0.0) || !std::isfinite(rate)) return FTSMC_LAW_E_ARGUMENT;
  h->rate = rate;
  return FTSMC_LAW_OK;
}

// numba's runtime: the kernel's code decrefs the arrays it views (numba.carray: no meminfo, so nothing is
// ever freed); a kernel that allocates is refused at export (its object then needs NRT_MemInfo_alloc*)
void NRT_MemInfo_call_dtor(void*) {}

}  // extern "C"
