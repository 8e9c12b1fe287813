// ftsmc._loop: the closed loop of ftsmc.simulate, the only integrator ftsmc has.
//
// One RK4 loop per run over a chunk of steps, calling Pinocchio's C++ directly (the nominal RNEA and
// the model terms a law declares, the plant's ABA) and the law: a compiled law's kernel through numba's
// public C ABI (a @cfunc generated from the kernel, called at its .address), or a Python law and a
// disturbance that depends on the state through callbacks into Python (the GIL held), as user callbacks
// enter MuJoCo. What Python samples ahead of the loop (references, time-only disturbances, measurement
// noise) comes in as arrays; the state, the held torque and the logs are the caller's arrays, updated in
// place. What a run does is set once in two typed objects: Options (mirroring ftsmc.RunOptions) and
// Job (the law, the buffers, the chunk). The reference loop in tests/reference_loop.py is the second
// implementation, written plainly in Python: the tests compare the two to the bit.

#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

// numpy's C API: a Python law gets fresh arrays made here (the cheapest way to hand it q, q̇ and the reference)
#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <numpy/arrayobject.h>

#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/serialization.hpp>

#include "law.hpp"

#ifdef FTSMC_MUJOCO
// MuJoCo's C API, for its types only: the functions are called at the addresses ftsmc.plants.mujoco reads off
// the mujoco package's own libmujoco (ctypes), so that ftsmc._loop neither links nor loads MuJoCo itself
#include <mujoco/mujoco.h>
#endif

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <exception>
#include <limits>
#include <memory>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

namespace nb = nanobind;
using namespace nb::literals;

namespace {

using Model = pinocchio::Model;
using Data = pinocchio::Data;
using VecX = Eigen::VectorXd;
using VecMap = Eigen::Map<VecX>;
using CVecMap = Eigen::Map<const VecX>;

using ftsmc_law_core::Kernel;
using namespace ftsmc_law_core;  // TERM_*, call_kernel, configuration, model_terms, evaluate

template <typename T>
using Arr = nb::ndarray<T, nb::numpy, nb::c_contig, nb::device::cpu>;
using ArrD = Arr<double>;

Model load_model(const std::string& text) {
  Model m;
  m.loadFromString(text);
  return m;
}

// What ftsmc.RunOptions says about the loop, bound as ftsmc._loop.Options: a new run option is a field
// here, its use in the loop below, and its line in tests/reference_loop.py.
struct Options {
  int64_t n_steps = 0;                // RK4 steps of dt after t0
  int64_t hold = 1;                   // control period in steps (1: the law in every RK4 stage)
  int64_t delay = 0;                  // measurement delay in control periods
  double dt = 0.0;                    // the RK4 step [s]
  double max_abs_state = 1e6;         // a joint position or velocity beyond it is divergence
  std::vector<double> torque_limit;   // |tau_i| <= limit_i [N m]; empty: none
  std::vector<double> viscous;        // plant friction [N m s/rad]; empty: none
  std::vector<double> coulomb;        // [N m]
  double smoothing = 1.0;             // Coulomb friction's tanh(v / smoothing) [rad/s]
  std::vector<double> coulomb2;       // a second Coulomb term per joint (the description's) [N m]; empty: none
  std::vector<double> smoothing2;     // its tanh(v / smoothing2_i) per joint [rad/s]
  double encoder_step = 0.0;          // the law reads q rounded to multiples of it [rad]; 0: not quantised
  bool zoh = false;                   // the law at control samples, its torque held (RunOptions.zero_order_hold)
  int64_t estimator = 0;              // q̇ the law reads: 0 measured, 1 filtered difference, 2/3 differentiator
  std::vector<double> estimator_p;    // ftsmc.sensing.estimator_vector: [α, 1/h] or [h, k1, k2, β]
  std::vector<double> slew_step;      // the motor's command moves at most this per RK4 step [N m]; empty: none
  std::vector<double> lag_half;       // exp(-2π bandwidth dt/2) of the motor's first-order lag; empty: none
  std::vector<double> lag_full;       // exp(-2π bandwidth dt)
};

// The law, the runs' buffers and the chunk of one call to Loop.run, bound as ftsmc._loop.Job
// (set by ftsmc._compiled, read here; every array C-contiguous, sized for the runs).
struct Job {
  // the law: a kernel's cfunc address; or Python laws without states, one per run (laws[b](t, q, dq,
  // (qd, dqd, ddqd)) called here with fresh arrays, returning tau); or a Python callback law(t, b) that
  // reads law_y, law_r and writes law_out = [tau, (unused), x_c dot] (a law with states). What is not a
  // float64 vector of nv values goes to law_check(tau, t, b), which converts it or raises naming the
  // law. A Python disturbance(t, b) reads dist_q, dist_v and writes dist_d.
  uintptr_t kernel = 0;
  bool accel = false;
  std::vector<int64_t> terms;
  nb::object law, laws, law_check, disturbance;
  ArrD law_y, law_r, law_out, dist_q, dist_v, dist_d;
  // the runs: parameters (B, np), state (B, ny), held torque and states, the measurements of a delay,
  // the noise of the current instant, retirement, errors; counters carried between chunks
  // the estimator's state (B, 2 nv) [z0 (last angle), z1 (velocity estimate)] and the motors' (B, 2 nv)
  // [u (slew-limited command), τ_m (torque)], zero-size where unused
  ArrD P, Y, HELD, HELD_DXC, S_NOW, MEAS, NOISE_NOW, dead_big, err, EST, ACT;
  Arr<uint8_t> alive;
  Arr<int64_t> dead_step, err_step, log_idx;
  ArrD L_y, L_s, L_tau, L_v;  // logs, run-major (B, logged samples, .); L_v the velocity estimate (or zero-size)
  int64_t n_samples = 0, log_i = 0;
  // the chunk: steps [c0, c0 + len(th)), its instants and samples
  int64_t c0 = 0;
  ArrD tk, th, Rk, Rh, Dk, Dh, NOISE;
  // MuJoCo as the plant (ftsmc.plants.mujoco; mj_model = 0: Pinocchio's ABA): its mjModel, one mjData per
  // thread, the C API's mj_step and the address of its process-global mjcb_control (read off the mujoco
  // package's libmujoco by ctypes), each joint's qpos and dof address, whether the integrator is RK4
  uintptr_t mj_model = 0, mj_step = 0, mj_control = 0, mj_time = 0;
  std::vector<uintptr_t> mj_data;
  std::vector<int64_t> mj_qadr, mj_dadr;
  bool mj_rk4 = true;
  // the plant (a code of Loop::execute's registry: 0 Pinocchio's ABA, 1 MuJoCo, 2 flexible joints), its numbers
  // (what the plant says they are), and its own states beyond [q, q̇, x_c]: (B, nz) and their logs (B, logged, nz),
  // zero-size for a plant without any
  int64_t plant = 0;
  std::vector<double> plant_p;
  ArrD Z, L_z;
};

// everything one call to run() shares between runs (read only), as raw pointers
struct Run {
  Kernel kernel;
  bool accel;
  std::vector<int64_t> terms;
  int64_t nv, nq, nc, ny, n2, np, nm, n_chunk, c0, n_steps, hold, delay;
  bool zoh, noise, has_dist, has_limit, has_friction;
  double dt, max_abs, fric_eps, encoder_step = 0.0;
  int64_t estimator = 0;
  const double* est_p = nullptr;
  const double *slew = nullptr, *lag_half = nullptr, *lag_full = nullptr;
  bool actuator = false;
  const double *tk, *th, *Rk, *Rh, *Dk, *Dh, *NOISE, *P, *limit, *visc, *coul;
  const double *coul2 = nullptr, *eps2 = nullptr;
  // the plant's code, numbers and own states (Job.plant, plant_p, Z, L_z; nz = 0: none)
  int64_t plant = 0, nz = 0, n_plant_p = 0;
  const double* plant_p = nullptr;
  double *Z = nullptr, *L_z = nullptr;
  const int64_t *vidx, *qidx, *log_idx;
  const uint8_t* cont;
  int64_t n_log, log_i0, n_samples0, n_inst, B;
  double *Y, *HELD, *HELD_DXC, *S_NOW, *MEAS, *NOISE_NOW, *L_y, *L_s, *L_tau, *dead_big, *err;
  double *EST = nullptr, *ACT = nullptr, *L_v = nullptr;
  uint8_t* alive;
  int64_t *dead_step, *err_step;
  PyObject *py_law = nullptr, *py_laws = nullptr, *py_check = nullptr, *py_dist = nullptr;  // borrowed from the Job
  double *law_y = nullptr, *law_r = nullptr, *law_out = nullptr, *dist_q = nullptr, *dist_v = nullptr,
         *dist_d = nullptr;

  // the law and the sizes of its vectors: y = [q, q̇, x_c] of ny, p of np, the model terms' m of nm
  void set_law(uintptr_t address, bool accelerate, const int64_t* codes, size_t n_codes, int64_t n_v, int64_t n_q,
               int64_t n_y, int64_t n_p) {
    kernel = reinterpret_cast<Kernel>(address);
    accel = accelerate;
    if (terms.size() != n_codes || !std::equal(terms.begin(), terms.end(), codes)) terms.assign(codes, codes + n_codes);
    nv = n_v;
    nq = n_q;
    ny = n_y;
    n2 = 2 * n_v;
    nc = n_y - n2;
    np = n_p;
    nm = terms_size(terms.data(), terms.size(), nv);
  }
};

inline double sgn(double x) { return static_cast<double>((x > 0.0) - (x < 0.0)); }

// One sample of the velocity estimator (ftsmc.sensing) on the measured angles q: its state est =
// [z0, z1] updated (started at the first angle and zero velocity when `first`), z1 into v.
// Differentiators by explicit Euler over h: e = z0 - q, z0 += h (z1 - k1 φ1(e)), z1 += h (-k2 φ2(e)),
// φ1 = (|e|^½ + β|e|^{3/2}) sign e, φ2 = ½ sign e + 2βe + (3/2)β²|e|² sign e (Levant's: β = 0).
void estimate(const Run& J, double* est, bool first, const double* q, double* v) {
  const int64_t nv = J.nv;
  double *z0 = est, *z1 = est + nv;
  const double* p = J.est_p;
  for (int64_t i = 0; i < nv; ++i) {
    if (first) {
      z0[i] = q[i];
      z1[i] = 0.0;
    }
    if (J.estimator == 1) {  // filtered difference: v += α ((q - q_prev)/h - v)
      const double raw = (q[i] - z0[i]) * p[1];
      z1[i] = z1[i] + p[0] * (raw - z1[i]);
      z0[i] = q[i];
    } else {
      const double h = p[0], k1 = p[1], k2 = p[2], beta = p[3];
      const double e = z0[i] - q[i], ae = std::abs(e), se = sgn(e), rt = std::sqrt(ae);
      const double phi1 = (rt + beta * ae * rt) * se;
      const double phi2 = 0.5 * se + 2.0 * beta * e + 1.5 * beta * beta * (ae * ae) * se;
      const double z0n = z0[i] + h * (z1[i] - k1 * phi1);
      z1[i] = z1[i] + h * (-k2 * phi2);
      z0[i] = z0n;
    }
    v[i] = z1[i];
  }
}

// one run's scratch, reused across its chunk
struct Scratch {
  void* mjd = nullptr;  // MuJoCo's mjData of this thread (a MuJoCo plant)
  Data plant, nominal;
  VecX Ys, Ym, YD, Yn, OUT, TAU, TAUD, MT, Qc, ACC, A0, AH, A1;
  std::vector<VecX> K;
  std::vector<double> KY, KR, KP;  // the kernel's copies of y, r, p: what it writes into them stays there
  // a plant's own states (nz of them): a stage's, the step's end, their four RK4 slopes; and its scratch (W)
  VecX Zs, Zn, W;
  std::vector<VecX> KZ;
  Scratch(const Model& pm, const Model* nm, int64_t ny, int64_t nv, int64_t nq, int64_t n_terms, int64_t nz = 0)
      : plant(pm), nominal(nm ? Data(*nm) : Data(pm)), Ys(ny), Ym(ny), YD(ny), Yn(ny), OUT(ny), TAU(nv),
        TAUD(nv), MT(std::max<int64_t>(n_terms, 1)), Qc(nq), ACC(nv), A0(nv), AH(nv), A1(nv), K(4, VecX(ny)),
        Zs(nz), Zn(nz), W(std::max<int64_t>(ny, nv)), KZ(4, VecX(nz)) {
    OUT.setZero();
    TAU.setZero();
  }
};

// What one step of a plant does, the loop's seam (Loop::advance_on calls a plant type P of Loop::execute's
// registry, bound once per Loop::run): `P.measured(J, S, Y, Z)` what the law measures of the run's state
// [q, q̇, x_c] and the plant's own states Z (nullptr without any); `P.start(J, S, b, t, Y, Z, r, d, ctl, held)` at
// the step's start (the law there, continuous, into S.TAU and S.OUT; with ctl false the held torque `held`);
// `P.step(J, S, b, j, Y, Z, applied, held_h, held_1)` from Y, Z over step j of the chunk into S.Yn, S.Zn (the
// applied torque at the step's start, midpoint and end: applied, held_h, held_1 when the torque is held);
// `P::check(J)` whether the Job holds the numbers and states the plant needs; `P.attach(S, w)` gives thread w's
// scratch what the plant keeps per thread.
struct Stepped {
  int status;   // 0 done, 1 the law's kernel failed, 2 the plant found the step unstable
  bool finite;  // every value of S.Yn (and S.Zn) finite
  double big;   // the largest |q|, |q̇| of S.Yn (and the largest |z| of S.Zn)
};

// the plants' codes (Job.plant), one per plant type of Loop::execute
enum PlantCode : int64_t { PLANT_ABA = 0, PLANT_MUJOCO = 1, PLANT_FLEXIBLE = 2, N_PLANTS = 3 };

#include "plants/flexible.hpp"
#include "plants/mujoco.hpp"

class Loop {
 public:
  Loop(const std::string& plant, const std::string& nominal, int threads)
      : plant_(load_model(plant)), has_nominal_(!nominal.empty()), threads_(std::max(1, threads)) {
    if (has_nominal_) nominal_ = load_model(nominal);
  }

  int64_t nv() const { return plant_.nv; }
  int64_t nq() const { return plant_.nq; }

  // the plant's joint maps (velocity index, configuration index, continuous?), set once for run() and law()
  void set_joints(Arr<int64_t> vidx, Arr<int64_t> qidx, Arr<uint8_t> cont) {
    if (static_cast<int64_t>(vidx.size()) != plant_.nv || qidx.size() != vidx.size() || cont.size() != vidx.size())
      throw std::invalid_argument("ftsmc._loop.set_joints: one entry per joint");
    vidx_.assign(vidx.data(), vidx.data() + vidx.size());
    qidx_.assign(qidx.data(), qidx.data() + qidx.size());
    cont_.assign(cont.data(), cont.data() + cont.size());
  }

  // The law once, for someone else's loop (Controller.step): out = [τ, s, ẋ_c] at y = [q, q̇, x_c] and
  // r = [qd; q̇d; q̈d], through the same code as a stage of the closed loop (model terms, kernel, nominal
  // RNEA for an acceleration-form law). Returns false if the kernel raised. Not reentrant: one call at a time.
  bool law(uintptr_t kernel, bool accel, Arr<int64_t> terms, double t, ArrD y, ArrD r, ArrD p, ArrD out) {
    Run& J = law_job_;
    const int64_t nv = plant_.nv, ny = static_cast<int64_t>(y.size());
    if (y.ndim() != 1 || out.ndim() != 1 || out.size() != y.size() || ny < 2 * nv || r.ndim() != 2 ||
        r.shape(0) != 3 || static_cast<int64_t>(r.shape(1)) != nv)
      throw std::invalid_argument("ftsmc._loop.law: y and out of the law's size, r of shape (3, nv)");
    if (accel && !has_nominal_) throw std::invalid_argument("an acceleration-form law needs the nominal model");
    bind_joints(J, "ftsmc._loop.law");
    J.set_law(kernel, accel, terms.data(), terms.size(), nv, plant_.nq, ny, static_cast<int64_t>(p.size()));
    J.noise = false;
    J.has_limit = false;
    J.P = p.data();
    J.err = law_err_.data();
    if (!law_scratch_ || law_scratch_->OUT.size() != ny || law_scratch_->MT.size() < std::max<int64_t>(J.nm, 1)) {
      law_scratch_ = std::make_unique<Scratch>(plant_, has_nominal_ ? &nominal_ : nullptr, ny, nv, plant_.nq, J.nm);
      law_err_.assign(1 + ny + 3 * nv, 0.0);
      J.err = law_err_.data();
    }
    Scratch& S = *law_scratch_;
    if (!control(J, S, 0, t, y.data(), r.data())) return false;
    double* o = out.data();
    for (int64_t i = 0; i < nv; ++i) o[i] = S.TAU[i];
    for (int64_t i = nv; i < ny; ++i) o[i] = S.OUT[i];
    return true;
  }

  // The compiled floor: µs per 4 (rnea + aba), what one RK4 step of the loop calls (per stage one
  // nominal RNEA, or the plant's without a nominal model, and one plant ABA), timed over `number` repeats.
  double floor_us(ArrD q, ArrD v, ArrD tau, int64_t number) {
    if (static_cast<int64_t>(q.size()) != plant_.nq || static_cast<int64_t>(v.size()) != plant_.nv ||
        static_cast<int64_t>(tau.size()) != plant_.nv)
      throw std::invalid_argument("ftsmc._loop.floor_us: q, v, tau of the plant's sizes");
    nb::gil_scoped_release release;
    const Model& nm = has_nominal_ ? nominal_ : plant_;
    Data dp(plant_), dn(nm);
    CVecMap qm(q.data(), plant_.nq), vm(v.data(), plant_.nv), tm(tau.data(), plant_.nv);
    double sink = 0.0;
    const auto t0 = std::chrono::steady_clock::now();
    for (int64_t k = 0; k < number; ++k)
      for (int s = 0; s < 4; ++s) {
        pinocchio::rnea(nm, dn, qm, vm, tm);
        pinocchio::aba(plant_, dp, qm, vm, dn.tau, pinocchio::Convention::WORLD);
        sink += dp.ddq[0];
      }
    const auto t1 = std::chrono::steady_clock::now();
    volatile double keep = sink;
    (void)keep;
    return std::chrono::duration<double, std::micro>(t1 - t0).count() / static_cast<double>(std::max<int64_t>(number, 1));
  }

  // Advance every live run over the steps [c0, c0 + len(th)) of opt.n_steps; returns the number of
  // control samples taken so far (all runs take the same ones). A Python law or disturbance runs with
  // the GIL held, on one thread; a compiled law releases it and runs on the loop's threads.
  int64_t run(const Options& opt, Job& job) {
    const Calls calls = check_job(job);
    Run J = bind(opt, job);
    check_sizes(J, opt, job);
    if (calls.any()) bind_python(J, job, calls);
    return execute(J, job, calls.any());
  }

  // what a Job asks of Python (its laws, its disturbance), every array of it set and of the right rank
  struct Calls {
    bool python_law = false, direct_laws = false, python_dist = false;
    bool any() const { return python_law || python_dist; }
  };
  Calls check_job(const Job& job) const {
    auto need = [](bool ok, const char* what) {
      if (!ok) throw std::invalid_argument(std::string("ftsmc._loop.run: ") + what);
    };
    for (const ArrD* a : {&job.P, &job.Y, &job.HELD, &job.HELD_DXC, &job.S_NOW, &job.MEAS, &job.NOISE_NOW,
                          &job.dead_big, &job.err, &job.EST, &job.ACT, &job.L_y, &job.L_s, &job.L_tau, &job.L_v,
                          &job.tk, &job.th, &job.Rk, &job.Rh, &job.Dk, &job.Dh, &job.NOISE, &job.Z, &job.L_z})
      need(a->is_valid(), "every array of the Job must be set (zero-size where unused)");
    need(job.alive.is_valid() && job.dead_step.is_valid() && job.err_step.is_valid() && job.log_idx.is_valid(),
         "alive, dead_step, err_step, log_idx must be set");
    Calls c;
    c.direct_laws = job.laws.is_valid() && !job.laws.is_none();
    c.python_law = c.direct_laws || (job.law.is_valid() && !job.law.is_none());
    c.python_dist = job.disturbance.is_valid() && !job.disturbance.is_none();
    need(c.python_law || job.kernel != 0, "a kernel address or a Python law");
    need(!(job.accel && !has_nominal_), "an acceleration-form law needs the nominal model");
    const ArrD &Y = job.Y, &P = job.P, &Rk = job.Rk, &th = job.th, &L_y = job.L_y, &NOISE = job.NOISE;
    need(Y.ndim() == 2 && P.ndim() == 2 && Rk.ndim() == 3 && th.ndim() == 1 && L_y.ndim() == 3 &&
             (NOISE.size() == 0 || NOISE.ndim() == 3),
         "Y, P (runs, .), Rk (steps, 3, nv), th (steps), L_y and NOISE 3-D");
    return c;
  }

  // the Run of one call: the Job's law, options, chunk and buffers as the loop reads them
  Run bind(const Options& opt, Job& job) const {
    const ArrD &Y = job.Y, &P = job.P, &Rk = job.Rk, &th = job.th, &L_y = job.L_y, &NOISE = job.NOISE;
    Run J;
    J.set_law(job.kernel, job.accel, job.terms.data(), job.terms.size(), plant_.nv, plant_.nq,
              static_cast<int64_t>(Y.shape(1)), static_cast<int64_t>(P.shape(1)));
    J.B = static_cast<int64_t>(Y.shape(0));
    J.n_chunk = static_cast<int64_t>(th.shape(0));
    J.c0 = job.c0;
    J.n_steps = opt.n_steps;
    J.hold = opt.hold;
    J.delay = opt.delay;
    J.zoh = opt.zoh;
    J.dt = opt.dt;
    J.max_abs = opt.max_abs_state;
    J.tk = job.tk.data();
    J.th = th.data();
    J.Rk = Rk.data();
    J.Rh = job.Rh.data();
    J.has_dist = job.Dk.size() > 0;
    J.Dk = job.Dk.data();
    J.Dh = job.Dh.data();
    J.noise = NOISE.size() > 0 || job.NOISE_NOW.size() > 0;
    J.NOISE = NOISE.data();
    J.n_inst = NOISE.size() > 0 ? static_cast<int64_t>(NOISE.shape(0)) : 0;
    J.NOISE_NOW = job.NOISE_NOW.data();
    J.P = P.data();
    J.has_limit = !opt.torque_limit.empty();
    J.limit = opt.torque_limit.data();
    J.has_friction = !opt.viscous.empty();
    J.visc = opt.viscous.data();
    J.coul = opt.coulomb.data();
    J.fric_eps = opt.smoothing;
    J.coul2 = opt.coulomb2.empty() ? nullptr : opt.coulomb2.data();
    J.eps2 = opt.smoothing2.empty() ? nullptr : opt.smoothing2.data();
    J.encoder_step = opt.encoder_step;
    J.estimator = opt.estimator;
    J.est_p = opt.estimator_p.data();
    J.actuator = !opt.slew_step.empty() || !opt.lag_half.empty();
    J.slew = opt.slew_step.empty() ? nullptr : opt.slew_step.data();
    J.lag_half = opt.lag_half.empty() ? nullptr : opt.lag_half.data();
    J.lag_full = opt.lag_full.empty() ? nullptr : opt.lag_full.data();
    J.plant = job.plant;
    J.plant_p = job.plant_p.data();
    J.n_plant_p = static_cast<int64_t>(job.plant_p.size());
    J.nz = job.Z.ndim() == 2 ? static_cast<int64_t>(job.Z.shape(1)) : 0;
    J.Z = job.Z.data();
    J.L_z = job.L_z.data();
    J.EST = job.EST.data();
    J.ACT = job.ACT.data();
    J.L_v = job.L_v.data();
    J.Y = Y.data();
    J.HELD = job.HELD.data();
    J.HELD_DXC = job.HELD_DXC.data();
    J.S_NOW = job.S_NOW.data();
    J.MEAS = job.MEAS.data();
    J.n_samples0 = job.n_samples;
    J.alive = job.alive.data();
    J.dead_step = job.dead_step.data();
    J.dead_big = job.dead_big.data();
    J.log_idx = job.log_idx.data();
    J.n_log = static_cast<int64_t>(job.log_idx.size());
    J.log_i0 = job.log_i;
    J.L_y = L_y.data();
    J.L_s = job.L_s.data();
    J.L_tau = job.L_tau.data();
    bind_joints(J, "ftsmc._loop.run");
    J.err_step = job.err_step.data();
    J.err = job.err.data();
    return J;
  }

  // every buffer the loop writes or reads per run sized for the Run's runs, every option for its joints
  void check_sizes(const Run& J, const Options& opt, const Job& job) const {
    check_shapes(J, job.Rk, job.Dk, job.NOISE, job.L_y);
    // every buffer the loop writes or reads per run, sized for B runs (a wrong one would be read out of bounds)
    const size_t B = static_cast<size_t>(J.B), nv = static_cast<size_t>(J.nv), n2 = static_cast<size_t>(J.n2);
    const size_t ny = static_cast<size_t>(J.ny), nc = static_cast<size_t>(J.nc), nl = static_cast<size_t>(J.n_log);
    const size_t nch = static_cast<size_t>(J.n_chunk);
    auto size = [&](bool ok, const char* what) {
      if (!ok) throw std::invalid_argument(std::string("ftsmc._loop.run: wrong size of ") + what);
    };
    size(J.ny >= J.n2, "Y");
    size(job.P.shape(0) == B, "P");
    size(job.tk.size() == nch + 1 && job.Rh.size() == nch * 3 * nv, "tk, Rh");
    size(!J.has_dist || (job.Dk.size() == (nch + 1) * nv && job.Dh.size() == nch * nv), "Dk, Dh");
    size(job.NOISE_NOW.size() == (J.noise ? B * n2 : 0), "NOISE_NOW");
    size(job.HELD.size() == B * nv && job.HELD_DXC.size() == B * nc && job.S_NOW.size() == B * nv,
         "HELD, HELD_DXC, S_NOW");
    size(opt.delay >= 0 && job.MEAS.size() == B * static_cast<size_t>(opt.delay + 1) * n2, "MEAS");
    size(job.alive.size() == B && job.dead_step.size() == B && job.dead_big.size() == B && job.err_step.size() == B,
         "per-run flags");
    size(job.err.size() == B * (1 + ny + 3 * nv), "err");
    size(job.L_s.size() == B * nl * nv && job.L_tau.size() == B * nl * nv, "L_s, L_tau");
    size(!J.has_limit || opt.torque_limit.size() == nv, "Options.torque_limit");
    size(!J.has_friction || (opt.viscous.size() == nv && opt.coulomb.size() == nv), "Options.viscous, coulomb");
    size((opt.coulomb2.empty() || (J.has_friction && opt.coulomb2.size() == nv)) &&
             opt.smoothing2.size() == opt.coulomb2.size(),
         "Options.coulomb2, smoothing2 (one per joint, with viscous and coulomb)");
    size(opt.hold >= 1 && opt.n_steps >= 0 && job.c0 >= 0 && job.log_i >= 0, "hold, n_steps, c0, log_i");
    size(J.plant >= 0 && J.plant < N_PLANTS && (job.mj_model != 0) == (J.plant == PLANT_MUJOCO),
         "plant (a plant's code; 1 with MuJoCo's model)");
    size((job.Z.size() == 0 || (job.Z.ndim() == 2 && job.Z.shape(0) == B)) &&
             job.L_z.size() == B * nl * static_cast<size_t>(J.nz),
         "Z (runs, the plant's states), L_z (runs, logged samples, the plant's states)");
    size(plant_checks(J), "plant_p, Z (the sizes the plant needs)");
    size(opt.zoh || !(opt.hold > 1 || opt.delay > 0 || opt.estimator != 0 || J.actuator),
         "Options.zoh (a control period, delay, estimator or actuator holds the torque)");
    size(opt.estimator >= 0 && opt.estimator <= 3 &&
             opt.estimator_p.size() == (opt.estimator == 0 ? 0 : (opt.estimator == 1 ? 2 : 4)),
         "Options.estimator, estimator_p");
    size(job.EST.size() == (opt.estimator ? B * n2 : 0) && job.L_v.size() == (opt.estimator ? B * nl * nv : 0),
         "EST, L_v");
    size((opt.slew_step.empty() || opt.slew_step.size() == nv) && opt.lag_half.size() == opt.lag_full.size() &&
             (opt.lag_half.empty() || opt.lag_half.size() == nv) && job.ACT.size() == (J.actuator ? B * n2 : 0),
         "Options.slew_step, lag_half, lag_full, ACT");
  }

  // the Python law's and disturbance's callbacks and buffers, checked
  void bind_python(Run& J, const Job& job, const Calls& c) const {
    const size_t B = static_cast<size_t>(J.B), nv = static_cast<size_t>(J.nv), ny = static_cast<size_t>(J.ny);
    auto size = [](bool ok, const char* what) {
    if (!ok) throw std::invalid_argument(std::string("ftsmc._loop.run: wrong size of ") + what);
    };
    if (c.python_law) {
      size(job.law_y.is_valid() && job.law_y.size() == ny && job.law_r.is_valid() && job.law_r.size() == 3 * nv &&
               job.law_out.is_valid() && job.law_out.size() == ny,
           "law_y, law_r, law_out");
      size(job.law_check.is_valid() && !job.law_check.is_none(), "law_check");
      if (c.direct_laws) {
        size(PyList_Check(job.laws.ptr()) && PyList_GET_SIZE(job.laws.ptr()) == static_cast<Py_ssize_t>(B) &&
                 J.ny == J.n2,
             "laws (a list of one law without states per run)");
        J.py_laws = job.laws.ptr();
      }
      J.py_law = c.direct_laws ? nullptr : job.law.ptr();
      J.py_check = job.law_check.ptr();
      J.law_y = job.law_y.data();
      J.law_r = job.law_r.data();
      J.law_out = job.law_out.data();
    }
    if (c.python_dist) {
      size(job.dist_q.is_valid() && job.dist_q.size() == nv && job.dist_v.is_valid() && job.dist_v.size() == nv &&
               job.dist_d.is_valid() && job.dist_d.size() == nv,
           "dist_q, dist_v, dist_d");
      J.py_dist = job.disturbance.ptr();
      J.dist_q = job.dist_q.data();
      J.dist_v = job.dist_v.data();
      J.dist_d = job.dist_d.data();
    }
  }

  // every run of J over the chunk on its plant, bound for this call: the plants' registry (Job.plant's code, its
  // plant type)
  int64_t execute(const Run& J, Job& job, bool python) const {
    switch (J.plant) {
      case PLANT_MUJOCO:
        return execute_on(MjPlant<Loop>(*this, J, job, threads_), J, job, python);
      case PLANT_FLEXIBLE:
        return execute_on(FlexiblePlant<Loop>{*this}, J, job, python);
      default:
        return execute_on(AbaPlant{*this}, J, job, python);
    }
  }

  // whether the Job holds the numbers and states its plant needs
  static bool plant_checks(const Run& J) {
    switch (J.plant) {
      case PLANT_MUJOCO:
        return MjPlant<Loop>::check(J);
      case PLANT_FLEXIBLE:
        return FlexiblePlant<Loop>::check(J);
      default:
        return AbaPlant::check(J);
    }
  }

  // every run of J over the chunk on the plant P (on the loop's threads, or on this one with the GIL held for
  // Python's calls)
  template <class Plant>
  int64_t execute_on(const Plant& P, const Run& J, Job& job, bool python) const {
    int64_t samples = job.n_samples;
    if (python) {  // calls into Python: the GIL stays held, one thread
      Scratch S(plant_, has_nominal_ ? &nominal_ : nullptr, J.ny, J.nv, J.nq, J.nm, J.nz);
      P.attach(S, 0);
      for (int64_t b = 0; b < J.B; ++b) samples = advance_on(P, J, S, b);
      return samples;
    }
    {
      nb::gil_scoped_release release;
      const int64_t n_threads = std::min<int64_t>(threads_, J.B);
      if (n_threads <= 1) {
        Scratch S(plant_, has_nominal_ ? &nominal_ : nullptr, J.ny, J.nv, J.nq, J.nm, J.nz);
        P.attach(S, 0);
        for (int64_t b = 0; b < J.B; ++b) samples = advance_on(P, J, S, b);
      } else {
        std::vector<std::thread> pool;
        std::vector<int64_t> got(n_threads, job.n_samples);
        std::vector<std::exception_ptr> errors(n_threads);
        for (int64_t w = 0; w < n_threads; ++w) {
          pool.emplace_back([&, w] {
            try {
              Scratch S(plant_, has_nominal_ ? &nominal_ : nullptr, J.ny, J.nv, J.nq, J.nm, J.nz);
              P.attach(S, w);
              for (int64_t b = w; b < J.B; b += n_threads) got[w] = advance_on(P, J, S, b);
            } catch (...) {
              errors[w] = std::current_exception();
            }
          });
        }
        for (auto& t : pool) t.join();
        for (auto& e : errors)
          if (e) std::rethrow_exception(e);
        samples = got[0];
      }
    }
    return samples;
  }

 private:
  Model plant_, nominal_;
  bool has_nominal_;
  int threads_;
  std::vector<int64_t> vidx_, qidx_;
  std::vector<uint8_t> cont_;
  Run law_job_{};
  std::unique_ptr<Scratch> law_scratch_;
  std::vector<double> law_err_;

  // the joint maps set_joints stored, for a Job of law() or run()
  void bind_joints(Run& J, const char* who) const {
    if (vidx_.size() != static_cast<size_t>(plant_.nv)) throw std::invalid_argument(std::string(who) + ": set_joints first");
    J.vidx = vidx_.data();
    J.qidx = qidx_.data();
    J.cont = cont_.data();
  }

  void check_shapes(const Run& J, const ArrD& Rk, const ArrD& Dk, const ArrD& NOISE, const ArrD& L_y) const {
    auto need = [](bool ok, const char* what) {
      if (!ok) throw std::invalid_argument(std::string("ftsmc._loop.run: ") + what);
    };
    need(J.nq == static_cast<int64_t>(plant_.nq), "plant size");
    need(static_cast<int64_t>(Rk.shape(0)) == J.n_chunk + 1 && Rk.shape(1) == 3 &&
             static_cast<int64_t>(Rk.shape(2)) == J.nv, "Rk shape");
    need(!J.has_dist || static_cast<int64_t>(Dk.shape(0)) == J.n_chunk + 1, "Dk shape");
    need(NOISE.size() == 0 || (static_cast<int64_t>(NOISE.shape(1)) == J.B &&
                               static_cast<int64_t>(NOISE.shape(2)) == J.n2), "NOISE shape");
    need(static_cast<int64_t>(L_y.shape(0)) == J.B && static_cast<int64_t>(L_y.shape(1)) == J.n_log &&
             static_cast<int64_t>(L_y.shape(2)) == J.ny, "L_y shape (runs, logged samples, state)");
  }

  // ---- what a plant's step calls (the plant types here and in src/cpp/plants/) ----
 public:
  // the model the loop advances (the plant-side robot as the engine gave it)
  const Model& plant_model() const { return plant_; }

  // Pinocchio's configuration of joint angles q (cos, sin for a continuous joint)
  static const double* config(const Run& J, const double* q, VecX& Qc) {
    return configuration(J.nv, J.nq, J.vidx, J.qidx, J.cont, q, Qc.data());
  }

  // f(t, b) in Python (the GIL is held); its exception propagates as itself
  static void call_back(PyObject* f, double ts, int64_t b) {
    PyObject* args[2] = {PyFloat_FromDouble(ts), PyLong_FromLongLong(static_cast<long long>(b))};
    PyObject* res = (args[0] && args[1]) ? PyObject_Vectorcall(f, args, 2, nullptr) : nullptr;
    Py_XDECREF(args[0]);
    Py_XDECREF(args[1]);
    if (!res) throw nb::python_error();
    Py_DECREF(res);
  }

  // The Python law's callback: it returns None having written law_out, or the law's torque itself (a
  // law without states), read here through the buffer protocol when it is a float64 vector of nv values
  // and otherwise handed to the checker (J.py_check(tau, t, b)), which converts it or raises naming the law.
  static void call_law(const Run& J, double ts, int64_t b) {
    PyObject* args[2] = {PyFloat_FromDouble(ts), PyLong_FromLongLong(static_cast<long long>(b))};
    PyObject* res = (args[0] && args[1]) ? PyObject_Vectorcall(J.py_law, args, 2, nullptr) : nullptr;
    if (res && res != Py_None && !read_vector(res, J.nv, J.law_out)) {
      PyObject* fixed = PyObject_CallFunctionObjArgs(J.py_check, res, args[0], args[1], nullptr);
      Py_DECREF(res);
      res = fixed;
      if (res && res != Py_None && !read_vector(res, J.nv, J.law_out)) {
        Py_DECREF(res);
        res = nullptr;
        PyErr_SetString(PyExc_TypeError, "ftsmc._loop: the law checker returned no float64 vector");
      }
    }
    Py_XDECREF(args[0]);
    Py_XDECREF(args[1]);
    if (!res) throw nb::python_error();
    Py_DECREF(res);
  }

  // a fresh float64 numpy vector holding src[0:n] (a new reference, or nullptr with the error set)
  static PyObject* new_vector(const double* src, int64_t n) {
    npy_intp dims[1] = {static_cast<npy_intp>(n)};
    PyObject* a = PyArray_SimpleNew(1, dims, NPY_DOUBLE);
    if (a) std::memcpy(PyArray_DATA(reinterpret_cast<PyArrayObject*>(a)), src, static_cast<size_t>(n) * sizeof(double));
    return a;
  }

  // run b's law without states, called from here: tau = laws[b](t, q, dq, (qd, dqd, ddqd)) on fresh arrays;
  // tau into law_out (through the checker when it is not a float64 vector of nv values)
  static void call_direct(const Run& J, double ts, int64_t b, const double* y, const double* r) {
    const int64_t nv = J.nv;
    PyObject* t = PyFloat_FromDouble(ts);
    PyObject* q = new_vector(y, nv);
    PyObject* dq = new_vector(y + nv, nv);
    PyObject* qd = new_vector(r, nv);
    PyObject* dqd = new_vector(r + nv, nv);
    PyObject* ddqd = new_vector(r + 2 * nv, nv);
    PyObject* ref = (qd && dqd && ddqd) ? PyTuple_Pack(3, qd, dqd, ddqd) : nullptr;
    PyObject* res = nullptr;
    if (t && q && dq && ref) {
      PyObject* args[4] = {t, q, dq, ref};
      res = PyObject_Vectorcall(PyList_GET_ITEM(J.py_laws, b), args, 4, nullptr);
    }
    Py_XDECREF(q);
    Py_XDECREF(dq);
    Py_XDECREF(qd);
    Py_XDECREF(dqd);
    Py_XDECREF(ddqd);
    Py_XDECREF(ref);
    if (res && !read_vector(res, nv, J.law_out)) {
      PyObject* bi = PyLong_FromLongLong(static_cast<long long>(b));
      PyObject* fixed = bi ? PyObject_CallFunctionObjArgs(J.py_check, res, t, bi, nullptr) : nullptr;
      Py_XDECREF(bi);
      Py_DECREF(res);
      res = fixed;
      if (res && !read_vector(res, nv, J.law_out)) {
        Py_DECREF(res);
        res = nullptr;
        PyErr_SetString(PyExc_TypeError, "ftsmc._loop: the law checker returned no float64 vector");
      }
    }
    Py_XDECREF(t);
    if (!res) throw nb::python_error();
    Py_DECREF(res);
  }

  // a float64 vector of n values (any stride) into out; false (no Python error set) if it is not one
  static bool read_vector(PyObject* obj, int64_t n, double* out) {
    Py_buffer v;
    if (PyObject_GetBuffer(obj, &v, PyBUF_RECORDS_RO) != 0) {
      PyErr_Clear();
      return false;
    }
    const bool ok = v.ndim == 1 && v.shape[0] == n && v.itemsize == 8 && v.format && std::string(v.format) == "d";
    if (ok)
      for (int64_t i = 0; i < n; ++i) std::memcpy(out + i, static_cast<const char*>(v.buf) + i * v.strides[0], 8);
    PyBuffer_Release(&v);
    return ok;
  }

  // the inputs at which a law failed, for Python to call it again there and say why; returns false
  static bool record_error(const Run& J, int64_t b, double ts, const double* y, const double* r) {
    const int64_t nv = J.nv, ny = J.ny;
    double* e = J.err + b * (1 + ny + 3 * nv);
    e[0] = ts;
    for (int64_t i = 0; i < ny; ++i) e[1 + i] = y[i];
    for (int64_t i = 0; i < 3 * nv; ++i) e[1 + ny + i] = r[i];
    return false;
  }

  // the torque limits, in place (np.clip: nan stays nan): every law's torque, compiled or Python, goes through here
  static void clip(const Run& J, double* tau) {
    if (!J.has_limit) return;
    for (int64_t i = 0; i < J.nv; ++i) {
      const double x = tau[i], lo = -J.limit[i], hi = J.limit[i];
      tau[i] = x < lo ? lo : (x > hi ? hi : x);
    }
  }

  // The generalised forces a plant adds to the applied torque at velocity v, into out: the disturbance d (or
  // none), the friction's two Coulomb terms and, with Viscous (Pinocchio's plant), its viscous part plus the
  // applied torque `applied`; without (MuJoCo's: its joint damping is the viscous part, the torque its motors),
  // the disturbance and Coulomb terms alone. One function for every plant, each expression as it always was.
  template <bool Viscous>
  static void joint_forces(const Run& J, const double* applied, const double* d, const double* v, double* out) {
    for (int64_t i = 0; i < J.nv; ++i) {
      double f = Viscous ? applied[i] + (d ? d[i] : 0.0) : (d ? d[i] : 0.0);
      if (J.has_friction) {
        if (Viscous)
          f = f - (J.visc[i] * v[i] + J.coul[i] * std::tanh(v[i] / J.fric_eps));
        else
          f = f - J.coul[i] * std::tanh(v[i] / J.fric_eps);
      }
      if (J.coul2) f = f - J.coul2[i] * std::tanh(v[i] / J.eps2[i]);
      out[i] = f;
    }
  }

  // a Python law: its inputs into the callback's buffers, the callback (which writes law_out), then the
  // torque, no sliding variable (nan) and the law's state derivatives; a non-finite output is an error
  // Python names (it calls the checked law again at these inputs). A Python exception propagates.
  static bool python_law(const Run& J, Scratch& S, int64_t b, double ts, const double* y, const double* r) {
    const int64_t nv = J.nv, ny = J.ny, n2 = J.n2;
    if (J.py_laws) {
      call_direct(J, ts, b, y, r);
    } else {
      std::copy(y, y + ny, J.law_y);
      std::copy(r, r + 3 * nv, J.law_r);
      call_law(J, ts, b);
    }
    bool finite = true;
    for (int64_t i = 0; i < nv; ++i) {
      S.OUT[i] = J.law_out[i];
      S.OUT[nv + i] = std::numeric_limits<double>::quiet_NaN();
      finite = finite && std::isfinite(J.law_out[i]);
    }
    for (int64_t i = n2; i < ny; ++i) {
      S.OUT[i] = J.law_out[i];
      finite = finite && std::isfinite(J.law_out[i]);
    }
    if (!finite) return record_error(J, b, ts, y, r);
    for (int64_t i = 0; i < nv; ++i) S.TAU[i] = S.OUT[i];
    clip(J, S.TAU.data());
    return true;
  }

  // a disturbance that depends on the state, from Python: d(t, q, v) into dist_d (checked there)
  static const double* python_disturbance(const Run& J, double ts, const double* y, int64_t b) {
    std::copy(y, y + J.nv, J.dist_q);
    std::copy(y + J.nv, y + J.n2, J.dist_v);
    call_back(J.py_dist, ts, b);
    return J.dist_d;
  }

  // measure (state + this sample's noise, encoders, the velocity estimator's sample when est is given),
  // then the law and its saturation: S.TAU and S.OUT at state y. Returns false if the kernel raised.
  bool control(const Run& J, Scratch& S, int64_t b, double ts, const double* y, const double* r,
               double* est = nullptr, bool first = false) const {
    const int64_t nv = J.nv, ny = J.ny;
    if (J.noise) {
      const double* nz = J.NOISE_NOW + b * J.n2;
      for (int64_t i = 0; i < J.n2; ++i) S.Ym[i] = y[i] + nz[i];
      for (int64_t i = J.n2; i < ny; ++i) S.Ym[i] = y[i] + 0.0;
      y = S.Ym.data();
    }
    if (J.encoder_step > 0.0) {  // encoders: each angle rounded to the nearest count (ties to even)
      if (y != S.Ym.data())
        for (int64_t i = 0; i < ny; ++i) S.Ym[i] = y[i];
      for (int64_t i = 0; i < nv; ++i) S.Ym[i] = J.encoder_step * std::nearbyint(S.Ym[i] / J.encoder_step);
      y = S.Ym.data();
    }
    if (est) {  // q̇ estimated from the measured angles
      if (y != S.Ym.data())
        for (int64_t i = 0; i < ny; ++i) S.Ym[i] = y[i];
      estimate(J, est, first, S.Ym.data(), S.Ym.data() + nv);
      y = S.Ym.data();
    }
    if (J.py_law || J.py_laws) return python_law(J, S, b, ts, y, r);
    const double* Q = config(J, y, S.Qc);
    // the kernel gets copies of its inputs (a law that writes into y, r or p changes neither the state,
    // the reference of the chunk nor its parameters; 3 nv + ny + np doubles a call)
    if (static_cast<int64_t>(S.KY.size()) < ny) S.KY.resize(ny);
    if (static_cast<int64_t>(S.KR.size()) < 3 * nv) S.KR.resize(3 * nv);
    if (static_cast<int64_t>(S.KP.size()) < J.np) S.KP.resize(J.np);
    const LawSpec law{J.kernel, J.accel, J.terms.data(), J.terms.size(), J.np, J.nm};
    const LawInputs at{ts, Q, y, ny, r, J.P + b * J.np};
    if (evaluate(law, has_nominal_ ? nominal_ : plant_, S.nominal, at, {S.MT.data(), S.KY.data(), S.KR.data(), S.KP.data()},
                 S.OUT.data(), S.TAU.data()) != 0)
      return record_error(J, b, ts, y, r);
    clip(J, S.TAU.data());
    return true;
  }

  // one RK4 stage at time ts, state y: K = [q̇, q̈, ẋ_c]; the torque evaluated here (ctl) or `held`
  // (the held command or the motor's torque at this stage)
  bool stage(const Run& J, Scratch& S, int64_t b, double ts, const double* y, const double* r, const double* d,
             VecX& K, bool ctl, const double* held) const {
    const int64_t nv = J.nv, n2 = J.n2;
    if (ctl && !control(J, S, b, ts, y, r)) return false;
    const double* applied = ctl ? S.TAU.data() : held;
    const double* v = y + nv;
    if (J.py_dist) d = python_disturbance(J, ts, y, b);
    joint_forces<true>(J, applied, d, v, S.TAUD.data());
    const double* Q = config(J, y, S.Qc);
    pinocchio::aba(plant_, S.plant, CVecMap(Q, J.nq), CVecMap(v, nv), S.TAUD, pinocchio::Convention::WORLD);
    for (int64_t i = 0; i < nv; ++i) {
      K[i] = v[i];
      K[nv + i] = S.plant.ddq[i];
    }
    for (int64_t i = n2; i < J.ny; ++i) K[i] = ctl ? S.OUT[i] : 0.0;
    return true;
  }

  // Pinocchio's plant: RK4 over the plant's ABA, the law (or the held torque) in each of its four stages
  struct AbaPlant {
    const Loop& L;
    static bool check(const Run& J) { return J.nz == 0 && J.n_plant_p == 0; }
    static void attach(Scratch&, int64_t) {}
    static const double* measured(const Run&, Scratch&, const double* Y, const double*) { return Y; }
    bool start(const Run& J, Scratch& S, int64_t b, double t, const double* Y, const double*, const double* rk,
               const double* dk, bool ctl, const double* held) const {
      return L.stage(J, S, b, t, Y, rk, dk, S.K[0], ctl, held);
    }
    Stepped step(const Run& J, Scratch& S, int64_t b, int64_t j, const double* Y, const double*, const double*,
                 const double* held_h, const double* held_1) const {
      const int64_t ny = J.ny, n2 = J.n2, nv = J.nv, nn = 3 * nv;
      const double half = 0.5 * J.dt;
      const double c = J.dt / 6.0;
      VecX &K0 = S.K[0], &K1 = S.K[1], &K2 = S.K[2], &K3 = S.K[3];
      const bool ctl = !J.zoh;
      const double* rh = J.Rh + j * nn;
      const double* dh = J.has_dist ? J.Dh + j * nv : nullptr;
      const double th = J.th[j];
      for (int64_t i = 0; i < ny; ++i) S.Ys[i] = Y[i] + half * K0[i];
      if (!L.stage(J, S, b, th, S.Ys.data(), rh, dh, K1, ctl, held_h)) return {1, true, 0.0};
      for (int64_t i = 0; i < ny; ++i) S.Ys[i] = Y[i] + half * K1[i];
      if (!L.stage(J, S, b, th, S.Ys.data(), rh, dh, K2, ctl, held_h)) return {1, true, 0.0};
      for (int64_t i = 0; i < ny; ++i) S.Ys[i] = Y[i] + J.dt * K2[i];
      if (!L.stage(J, S, b, J.tk[j + 1], S.Ys.data(), J.Rk + (j + 1) * nn, J.has_dist ? J.Dk + (j + 1) * nv : nullptr,
                   K3, ctl, held_1))
        return {1, true, 0.0};
      double big = 0.0;
      bool finite = true;
      for (int64_t i = 0; i < ny; ++i) {
        const double v = Y[i] + c * (K0[i] + 2.0 * K1[i] + 2.0 * K2[i] + K3[i]);
        S.Yn[i] = v;
        if (!std::isfinite(v))
          finite = false;
        else if (i < n2 && std::abs(v) > big)
          big = std::abs(v);
      }
      return {0, finite, big};
    }
  };

  // run b over the chunk on the plant P; returns the number of control samples taken by its end
  template <class Plant>
  int64_t advance_on(const Plant& P, const Run& J, Scratch& S, int64_t b) const {
    const int64_t nv = J.nv, n2 = J.n2, ny = J.ny, nc = J.nc, nn = 3 * nv;
    int64_t ns = J.n_samples0;
    if (!J.alive[b]) return count_samples(J, ns);
    double* Y = J.Y + b * ny;
    double* HELD = J.HELD + b * nv;
    double* HELD_DXC = J.HELD_DXC + b * nc;
    double* S_NOW = J.S_NOW + b * nv;
    double* MEAS = J.MEAS + b * (J.delay + 1) * n2;
    double* NOISE_NOW = J.NOISE_NOW + b * n2;
    double* EST = J.estimator ? J.EST + b * n2 : nullptr;
    double* ACT = J.actuator ? J.ACT + b * n2 : nullptr;
    double* Z = J.nz ? J.Z + b * J.nz : nullptr;  // the plant's own states (none: nullptr)
    int64_t li = J.log_i0, inst = 0;
    int64_t next = li < J.n_log ? J.log_idx[li] : -1;
    for (int64_t j = 0; j < J.n_chunk; ++j) {
      const int64_t step = J.c0 + j;
      const double t = J.tk[j];
      const bool sample = step % J.hold == 0;
      const double* rk = J.Rk + j * nn;
      const double* dk = J.has_dist ? J.Dk + j * nv : nullptr;
      if (sample && J.noise && inst < J.n_inst) {
        const double* nz = J.NOISE + (inst * J.B + b) * n2;
        for (int64_t i = 0; i < n2; ++i) NOISE_NOW[i] = nz[i];
        ++inst;
      }
      const double* applied;
      const double *held_h = HELD, *held_1 = HELD;
      if (!J.zoh) {  // the law at the step's start (MuJoCo's step uses it at its first stage)
        if (!P.start(J, S, b, t, Y, Z, rk, dk, true, HELD)) return fail(J, b, step, ns);
        applied = S.TAU.data();
        if (step == next)
          for (int64_t i = 0; i < nv; ++i) S_NOW[i] = S.OUT[nv + i];
      } else {
        if (sample) {
          const double* measured = P.measured(J, S, Y, Z);
          if (J.delay) {
            const int64_t d1 = J.delay + 1;
            double* slot = MEAS + (ns % d1) * n2;
            for (int64_t i = 0; i < n2; ++i) slot[i] = measured[i];
            const double* old = MEAS + (std::max<int64_t>(0, ns - J.delay) % d1) * n2;
            for (int64_t i = 0; i < n2; ++i) S.YD[i] = old[i];
            for (int64_t i = n2; i < ny; ++i) S.YD[i] = Y[i];
            measured = S.YD.data();
          }
          const bool first = ns == 0;
          ++ns;
          if (!control(J, S, b, t, measured, rk, EST, first)) return fail(J, b, step, ns);
          for (int64_t i = 0; i < nv; ++i) HELD[i] = S.TAU[i];
          for (int64_t i = 0; i < nc; ++i) HELD_DXC[i] = S.OUT[n2 + i];
          for (int64_t i = 0; i < nv; ++i) S_NOW[i] = S.OUT[nv + i];
        }
        applied = HELD;
        if (ACT) {  // the motors between the held command and the plant, over this step
          motor(J, S, ACT, HELD, step == 0);
          applied = S.A0.data();
          held_h = S.AH.data();
          held_1 = S.A1.data();
        }
        if (!P.start(J, S, b, t, Y, Z, rk, dk, false, applied)) return fail(J, b, step, ns);
      }
      if (step == next) {
        double* ly = J.L_y + (b * J.n_log + li) * ny;  // logs are run-major: (B, n_log, ·)
        double* ls = J.L_s + (b * J.n_log + li) * nv;
        double* lt = J.L_tau + (b * J.n_log + li) * nv;
        for (int64_t i = 0; i < ny; ++i) ly[i] = Y[i];
        for (int64_t i = 0; i < nv; ++i) {
          ls[i] = S_NOW[i];
          lt[i] = applied[i];
        }
        if (EST) {
          double* lv = J.L_v + (b * J.n_log + li) * nv;
          for (int64_t i = 0; i < nv; ++i) lv[i] = EST[nv + i];
        }
        if (Z) {
          double* lz = J.L_z + (b * J.n_log + li) * J.nz;
          for (int64_t i = 0; i < J.nz; ++i) lz[i] = Z[i];
        }
        ++li;
        next = li < J.n_log ? J.log_idx[li] : -1;
      }
      if (step == J.n_steps) break;
      const Stepped st = P.step(J, S, b, j, Y, Z, applied, held_h, held_1);
      if (st.status == 1) return fail(J, b, step, ns);
      const bool finite = st.finite;
      const double big = st.big;
      if (J.zoh && (step + 1) % J.hold == 0) {
        const double h = static_cast<double>(J.hold) * J.dt;
        for (int64_t i = 0; i < nc; ++i) S.Yn[n2 + i] = Y[n2 + i] + h * HELD_DXC[i];
      }
      if (!finite || big > J.max_abs) {  // retired: its last finite state kept for the diagnosis
        J.alive[b] = 0;
        J.dead_step[b] = step;
        J.dead_big[b] = finite ? big : std::numeric_limits<double>::quiet_NaN();
        return count_samples(J, ns, step + 1);
      }
      for (int64_t i = 0; i < ny; ++i) Y[i] = S.Yn[i];
      for (int64_t i = 0; i < J.nz; ++i) Z[i] = S.Zn[i];
      if (ACT && J.lag_full)
        for (int64_t i = 0; i < nv; ++i) ACT[nv + i] = S.A1[i];  // the motor's torque at the step's end
    }
    return ns;
  }

  // The motors over one RK4 step from the held command cmd: u moves toward it by at most slew_step
  // (u = cmd without a slew limit), the torque τ_m lags u, τ_m(s) = u + (τ_m0 - u) e^(-2π bandwidth s),
  // into S.A0, S.AH, S.A1 at s = 0, dt/2, dt (u itself without a lag); both start at the first command.
  static void motor(const Run& J, Scratch& S, double* act, const double* cmd, bool first) {
    const int64_t nv = J.nv;
    double *u = act, *m = act + nv;
    for (int64_t i = 0; i < nv; ++i) {
      if (first) {
        u[i] = cmd[i];
        m[i] = cmd[i];
      } else if (J.slew) {
        const double d = cmd[i] - u[i], lim = J.slew[i];
        u[i] = u[i] + (d < -lim ? -lim : (d > lim ? lim : d));
      } else {
        u[i] = cmd[i];
      }
      if (J.lag_half) {
        S.A0[i] = m[i];
        S.AH[i] = u[i] + (m[i] - u[i]) * J.lag_half[i];
        S.A1[i] = u[i] + (m[i] - u[i]) * J.lag_full[i];
      } else {
        S.A0[i] = u[i];
        S.AH[i] = u[i];
        S.A1[i] = u[i];
      }
    }
  }

  // the samples every run takes by the end of the chunk, for a run that stopped at step `from`
  static int64_t count_samples(const Run& J, int64_t ns, int64_t from = -1) {
    if (!J.zoh) return ns;
    const int64_t start = from < 0 ? J.c0 : from;
    const int64_t end = std::min(J.c0 + J.n_chunk, J.n_steps + 1);
    for (int64_t s = start; s < end; ++s)
      if (s % J.hold == 0) ++ns;
    return ns;
  }

  static int64_t fail(const Run& J, int64_t b, int64_t step, int64_t ns) {
    J.err_step[b] = step;
    J.alive[b] = 0;
    return ns;
  }
};

}  // namespace

NB_MODULE(_loop, m) {
  m.doc() = "ftsmc's closed loop (RK4 over Pinocchio's C++; a law's numba cfunc by address, or a Python callback)";
  m.attr("PINOCCHIO_VERSION") = PINOCCHIO_VERSION;
  // the plants' codes (Job.plant) of Loop::execute's registry, for the engines that set them
  m.attr("PLANT_ABA") = static_cast<int64_t>(PLANT_ABA);
  m.attr("PLANT_MUJOCO") = static_cast<int64_t>(PLANT_MUJOCO);
  m.attr("PLANT_FLEXIBLE") = static_cast<int64_t>(PLANT_FLEXIBLE);
#ifdef FTSMC_MUJOCO
  m.attr("MUJOCO_VERSION") = mjVERSION_HEADER;  // the headers' (mj_version() of the library must equal it)
#else
  m.attr("MUJOCO_VERSION") = nb::none();
#endif
  if (_import_array() < 0) throw nb::python_error();  // numpy's C API, for the arrays handed to Python laws
  nb::class_<Options>(m, "Options", "What ftsmc.RunOptions says about the loop (ftsmc._compiled.loop_options).")
      .def(nb::init<>())
      .def_rw("n_steps", &Options::n_steps)
      .def_rw("hold", &Options::hold)
      .def_rw("delay", &Options::delay)
      .def_rw("dt", &Options::dt)
      .def_rw("max_abs_state", &Options::max_abs_state)
      .def_rw("torque_limit", &Options::torque_limit)
      .def_rw("viscous", &Options::viscous)
      .def_rw("coulomb", &Options::coulomb)
      .def_rw("smoothing", &Options::smoothing)
      .def_rw("coulomb2", &Options::coulomb2)
      .def_rw("smoothing2", &Options::smoothing2)
      .def_rw("encoder_step", &Options::encoder_step)
      .def_rw("zoh", &Options::zoh)
      .def_rw("estimator", &Options::estimator)
      .def_rw("estimator_p", &Options::estimator_p)
      .def_rw("slew_step", &Options::slew_step)
      .def_rw("lag_half", &Options::lag_half)
      .def_rw("lag_full", &Options::lag_full);
  nb::class_<Job>(m, "Job", "The law, the runs' buffers and the current chunk of one simulate call.")
      .def(nb::init<>())
      .def_rw("kernel", &Job::kernel)
      .def_rw("accel", &Job::accel)
      .def_rw("terms", &Job::terms)
      .def_rw("law", &Job::law, nb::arg("law").none())
      .def_rw("laws", &Job::laws, nb::arg("laws").none())
      .def_rw("law_check", &Job::law_check, nb::arg("law_check").none())
      .def_rw("disturbance", &Job::disturbance, nb::arg("disturbance").none())
      .def_rw("law_y", &Job::law_y)
      .def_rw("law_r", &Job::law_r)
      .def_rw("law_out", &Job::law_out)
      .def_rw("dist_q", &Job::dist_q)
      .def_rw("dist_v", &Job::dist_v)
      .def_rw("dist_d", &Job::dist_d)
      .def_rw("P", &Job::P)
      .def_rw("Y", &Job::Y)
      .def_rw("HELD", &Job::HELD)
      .def_rw("HELD_DXC", &Job::HELD_DXC)
      .def_rw("S_NOW", &Job::S_NOW)
      .def_rw("MEAS", &Job::MEAS)
      .def_rw("NOISE_NOW", &Job::NOISE_NOW)
      .def_rw("dead_big", &Job::dead_big)
      .def_rw("err", &Job::err)
      .def_rw("EST", &Job::EST)
      .def_rw("ACT", &Job::ACT)
      .def_rw("L_v", &Job::L_v)
      .def_rw("alive", &Job::alive)
      .def_rw("dead_step", &Job::dead_step)
      .def_rw("err_step", &Job::err_step)
      .def_rw("log_idx", &Job::log_idx)
      .def_rw("L_y", &Job::L_y)
      .def_rw("L_s", &Job::L_s)
      .def_rw("L_tau", &Job::L_tau)
      .def_rw("n_samples", &Job::n_samples)
      .def_rw("log_i", &Job::log_i)
      .def_rw("c0", &Job::c0)
      .def_rw("tk", &Job::tk)
      .def_rw("th", &Job::th)
      .def_rw("Rk", &Job::Rk)
      .def_rw("Rh", &Job::Rh)
      .def_rw("Dk", &Job::Dk)
      .def_rw("Dh", &Job::Dh)
      .def_rw("NOISE", &Job::NOISE)
      .def_rw("mj_model", &Job::mj_model)
      .def_rw("mj_step", &Job::mj_step)
      .def_rw("mj_control", &Job::mj_control)
      .def_rw("mj_time", &Job::mj_time)
      .def_rw("mj_data", &Job::mj_data)
      .def_rw("mj_qadr", &Job::mj_qadr)
      .def_rw("mj_dadr", &Job::mj_dadr)
      .def_rw("mj_rk4", &Job::mj_rk4)
      .def_rw("plant", &Job::plant)
      .def_rw("plant_p", &Job::plant_p)
      .def_rw("Z", &Job::Z)
      .def_rw("L_z", &Job::L_z);
  m.def(
      "differentiate",
      [](int64_t estimator, std::vector<double> p, ArrD q) {
        if (q.ndim() != 2 || estimator < 1 || estimator > 3 || p.size() != (estimator == 1 ? 2u : 4u))
          throw std::invalid_argument("ftsmc._loop.differentiate: q of shape (samples, signals), an estimator code 1-3 and its parameters");
        const int64_t n = static_cast<int64_t>(q.shape(0)), k = static_cast<int64_t>(q.shape(1));
        Run J;
        J.nv = k;
        J.estimator = estimator;
        J.est_p = p.data();
        std::vector<double> est(2 * k, 0.0), v(k);
        auto* out = new double[std::max<int64_t>(n * k, 1)];
        for (int64_t j = 0; j < n; ++j) {
          estimate(J, est.data(), j == 0, q.data() + j * k, v.data());
          for (int64_t i = 0; i < k; ++i) out[j * k + i] = v[i];
        }
        nb::capsule owner(out, [](void* ptr) noexcept { delete[] static_cast<double*>(ptr); });
        return ArrD(out, {static_cast<size_t>(n), static_cast<size_t>(k)}, owner);
      },
      "estimator"_a, "p"_a, "q"_a,
      "The velocity estimate at each sample of the angles q (samples, signals), by the loop's estimator code.");
  nb::class_<Loop>(m, "Loop")
      .def(nb::init<const std::string&, const std::string&, int>(), "plant"_a, "nominal"_a, "threads"_a = 1)
      .def_prop_ro("nv", &Loop::nv)
      .def_prop_ro("nq", &Loop::nq)
      .def("floor_us", &Loop::floor_us, "q"_a, "v"_a, "tau"_a, "number"_a)
      .def("set_joints", &Loop::set_joints, "vidx"_a, "qidx"_a, "cont"_a)
      .def("law", &Loop::law)
      .def("run", &Loop::run, "options"_a, "job"_a);
}
