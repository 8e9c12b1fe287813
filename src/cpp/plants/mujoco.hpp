// MuJoCo as a plant of ftsmc's compiled loop: MuJoCo's mj_step (its integrator: RK4, implicitfast, implicit or
// Euler) advances the arm, the law (or the held torque) at each of its stages through MuJoCo's control callback.
// The plant is bound once per call of Loop::run from the Job's MuJoCo fields (ftsmc.plants.mujoco sets them): its
// mjModel, one mjData per thread, the C API's mj_step and the addresses of the process-global mjcb_control and
// mjcb_time (read off the mujoco package's own libmujoco by ctypes: ftsmc._loop neither links nor loads MuJoCo),
// each joint's qpos and dof address, whether the integrator is RK4. tests/mujoco_oracle.py is the second
// implementation, in Python over the mujoco package.
//
// Included by loop.cpp after Job, Run, Scratch and Stepped; L is the Loop (its plant services: control,
// joint_forces, python_disturbance).
#pragma once

#ifdef FTSMC_MUJOCO

// the MuJoCo step under way on this thread (MuJoCo's control callback is process-global): its MjStep
thread_local void* tl_mj_step = nullptr;

template <class L>
struct MjPlant {
  using StepFn = void (*)(const mjModel*, mjData*);

  // one MuJoCo step of run b under way: the stages' instants, references, time-only disturbances and held
  // torques (stage 0 at the step's start, 1 and 2 at its midpoint, 3 at its end: MuJoCo's RK4 calls the
  // control callback once per stage; its other integrators once, at stage 0)
  struct Step {
    const MjPlant* plant;
    const Run* J;
    Scratch* S;
    int64_t b;
    int stage;
    double ts[4];
    const double* r[4];
    const double* d[4];
    const double* held[4];
    bool failed;
    std::exception_ptr err;
  };

  // sets MuJoCo's process-global mjcb_control (at address `slot`) to ftsmc's for its lifetime, and its mjcb_time
  // (at `time_slot`, 0: left alone) to none: MuJoCo's profiler, which the mujoco package turns on by installing a
  // timer and which calls it twice per pipeline stage, is off during ftsmc's run (mjData.timer is not what a run
  // reads); both restored at the end
  struct Callbacks {
    uintptr_t slot, time_slot;
    uintptr_t old = 0, old_time = 0;
    Callbacks(uintptr_t s, uintptr_t ts) : slot(s), time_slot(ts) {
      auto* p = reinterpret_cast<mjfGeneric*>(slot);
      old = reinterpret_cast<uintptr_t>(*p);
      *p = &MjPlant::callback;
      if (time_slot) {
        auto* q = reinterpret_cast<mjfTime*>(time_slot);
        old_time = reinterpret_cast<uintptr_t>(*q);
        *q = nullptr;
      }
    }
    Callbacks(const Callbacks&) = delete;
    Callbacks& operator=(const Callbacks&) = delete;
    ~Callbacks() {
      *reinterpret_cast<mjfGeneric*>(slot) = reinterpret_cast<mjfGeneric>(old);
      if (time_slot) *reinterpret_cast<mjfTime*>(time_slot) = reinterpret_cast<mjfTime>(old_time);
    }
  };

  const L& loop;
  const mjModel* model;
  StepFn mj_step;
  const int64_t *qadr, *dadr;
  bool rk4;
  const std::vector<uintptr_t>& data;  // one mjData per thread
  Callbacks callbacks;                 // set while the plant is bound: one Loop::run

  // the plant of `job` for the Run J on `threads` threads, every MuJoCo field of the Job checked first
  MjPlant(const L& l, const Run& J, const Job& job, int64_t threads)
      : loop(l),
        model(reinterpret_cast<const mjModel*>(checked(J, job, threads).mj_model)),
        mj_step(reinterpret_cast<StepFn>(job.mj_step)),
        qadr(job.mj_qadr.data()),
        dadr(job.mj_dadr.data()),
        rk4(job.mj_rk4),
        data(job.mj_data),
        callbacks(job.mj_control, job.mj_time) {}

  static const Job& checked(const Run& J, const Job& job, int64_t threads) {
    const size_t nv = static_cast<size_t>(J.nv);
    if (!(job.mj_model != 0 && job.mj_step != 0 && job.mj_control != 0 && job.mj_qadr.size() == nv &&
          job.mj_dadr.size() == nv && static_cast<int64_t>(job.mj_data.size()) >= std::min<int64_t>(threads, J.B)))
      throw std::invalid_argument(
          "ftsmc._loop.run: wrong size of mj_model, mj_step, mj_control, mj_qadr, mj_dadr, mj_data (MuJoCo: one "
          "mjData per thread)");
    return job;
  }

  static bool check(const Run& J) { return J.nz == 0 && J.n_plant_p == 0; }

  // thread w's scratch: its mjData
  void attach(Scratch& S, int64_t w) const { S.mjd = reinterpret_cast<void*>(data[static_cast<size_t>(w)]); }

  static const double* measured(const Run&, Scratch&, const double* Y, const double*) { return Y; }

  bool start(const Run& J, Scratch& S, int64_t b, double t, const double* Y, const double*, const double* rk,
             const double*, bool ctl, const double*) const {
    return !ctl || loop.control(J, S, b, t, Y, rk);
  }

  Stepped step(const Run& J, Scratch& S, int64_t b, int64_t j, const double* Y, const double*,
               const double* applied, const double* held_h, const double* held_1) const {
    const int st = integrate(J, S, b, j, Y, applied, held_h, held_1);
    double big = 0.0;
    bool finite = st == 0;
    for (int64_t i = 0; st != 1 && finite && i < J.ny; ++i) {
      const double v = S.Yn[i];
      if (!std::isfinite(v))
        finite = false;
      else if (i < J.n2 && std::abs(v) > big)
        big = std::abs(v);
    }
    return {st == 1 ? 1 : 0, finite, big};
  }

  static void callback(const mjModel*, mjData* d) {
    auto* c = static_cast<Step*>(tl_mj_step);
    if (c) c->plant->stage(*c, d);  // nullptr: another MuJoCo user's step on this thread; nothing of ftsmc's
  }

  // a stage of MuJoCo's step: the generalised forces (the disturbance, the Coulomb friction: the viscous part
  // is MuJoCo's own joint damping) into qfrc_applied; the torque into the motors' ctrl (held, or the law at
  // this stage: at stage 0 the one computed before the step, at the same state), the law's state derivatives
  // into the state actuators' ctrl (MuJoCo integrates them as activations). Nothing thrown into MuJoCo.
  void stage(Step& c, mjData* d) const {
    const Run& J = *c.J;
    Scratch& S = *c.S;
    const int64_t nv = J.nv, n2 = J.n2, nc = J.nc;
    const int s = std::min(c.stage, 3);
    c.stage = rk4 ? c.stage + 1 : 0;
    double* y = S.Ys.data();
    for (int64_t i = 0; i < nv; ++i) {
      y[i] = d->qpos[qadr[i]];
      y[nv + i] = d->qvel[dadr[i]];
    }
    for (int64_t i = 0; i < nc; ++i) y[n2 + i] = d->act[i];
    try {
      const double* dist = c.d[s];
      if (J.py_dist) dist = L::python_disturbance(J, c.ts[s], y, c.b);
      L::template joint_forces<false>(J, nullptr, dist, y + nv, S.TAUD.data());
      for (int64_t i = 0; i < nv; ++i) d->qfrc_applied[dadr[i]] = S.TAUD[i];
      if (J.zoh) {
        for (int64_t i = 0; i < nv; ++i) d->ctrl[i] = c.held[s][i];
        for (int64_t i = 0; i < nc; ++i) d->ctrl[nv + i] = 0.0;
        return;
      }
      if (s > 0 && !loop.control(J, S, c.b, c.ts[s], y, c.r[s])) {
        c.failed = true;
        for (int64_t i = 0; i < nv + nc; ++i) d->ctrl[i] = 0.0;
        return;
      }
      for (int64_t i = 0; i < nv; ++i) d->ctrl[i] = S.TAU[i];
      for (int64_t i = 0; i < nc; ++i) d->ctrl[nv + i] = S.OUT[n2 + i];
    } catch (...) {
      if (!c.err) c.err = std::current_exception();
      for (int64_t i = 0; i < nv + nc; ++i) d->ctrl[i] = 0.0;
    }
  }

  // MuJoCo's step of run b from state Y over step j of the chunk into S.Yn: 0, or 1 (the law's kernel
  // failed), or 2 (MuJoCo found the step unstable: a non-finite or huge acceleration or control, which it
  // would have reset or zeroed)
  int integrate(const Run& J, Scratch& S, int64_t b, int64_t j, const double* Y, const double* held0,
                const double* heldh, const double* held1) const {
    const int64_t nv = J.nv, n2 = J.n2, nc = J.nc, nn = 3 * nv;
    mjData* d = static_cast<mjData*>(S.mjd);
    for (int64_t i = 0; i < nv; ++i) {
      d->qpos[qadr[i]] = Y[i];
      d->qvel[dadr[i]] = Y[nv + i];
    }
    for (int64_t i = 0; i < nc; ++i) d->act[i] = Y[n2 + i];
    d->time = J.tk[j];
    const double* dk = J.has_dist ? J.Dk + j * nv : nullptr;
    const double* dh = J.has_dist ? J.Dh + j * nv : nullptr;
    const double* dk1 = J.has_dist ? J.Dk + (j + 1) * nv : nullptr;
    const double* rh = J.Rh + j * nn;
    Step c{this,
           &J,
           &S,
           b,
           0,
           {J.tk[j], J.th[j], J.th[j], J.tk[j + 1]},
           {J.Rk + j * nn, rh, rh, J.Rk + (j + 1) * nn},
           {dk, dh, dh, dk1},
           {held0, heldh, heldh, held1},
           false,
           nullptr};
    const int bad_acc = d->warning[mjWARN_BADQACC].number, bad_ctrl = d->warning[mjWARN_BADCTRL].number;
    tl_mj_step = &c;
    mj_step(model, d);
    tl_mj_step = nullptr;
    if (c.err) std::rethrow_exception(c.err);
    if (c.failed) return 1;
    if (d->warning[mjWARN_BADQACC].number != bad_acc || d->warning[mjWARN_BADCTRL].number != bad_ctrl) return 2;
    for (int64_t i = 0; i < nv; ++i) {
      S.Yn[i] = d->qpos[qadr[i]];
      S.Yn[nv + i] = d->qvel[dadr[i]];
    }
    for (int64_t i = 0; i < nc; ++i) S.Yn[n2 + i] = d->act[i];
    return 0;
  }
};

#else  // built without MuJoCo's headers: the plant refuses to bind, before any run

template <class L>
struct MjPlant {
  MjPlant(const L&, const Run&, const Job&, int64_t) {
    throw std::invalid_argument("ftsmc._loop was built without MuJoCo's headers (mujoco-core at build time)");
  }
  static bool check(const Run&) { return true; }  // its constructor says why not
  void attach(Scratch&, int64_t) const {}
  static const double* measured(const Run&, Scratch&, const double* Y, const double*) { return Y; }
  bool start(const Run&, Scratch&, int64_t, double, const double*, const double*, const double*, const double*, bool,
             const double*) const {
    return false;
  }
  Stepped step(const Run&, Scratch&, int64_t, int64_t, const double*, const double*, const double*, const double*,
               const double*) const {
    return {1, false, 0.0};
  }
};

#endif
