// Flexible joints (Spong, 1987) as a plant of ftsmc's compiled loop: each joint an elastic transmission between
// its motor (angle θ) and its link (angle q),
//
//   link side   M(q) q̈ + C(q, q̇) q̇ + g(q) = K (θ − q) + D (θ̇ − q̇) + d − τ_f(q̇)
//   motor side  B θ̈ + K (θ − q) + D (θ̇ − q̇) + D_m θ̇ = τ
//
// with M the link-side model (the plant-side robot without its rotor inertia: the engine gives it so), B the
// rotor inertia on the motor side, K the joint stiffness, D the transmission's damping, D_m the motor's viscous
// friction, d the disturbance and τ_f the joint friction the rigid plant applies (Loop::joint_forces). RK4 over
// the 4 nv (+ the law's) states: [q, q̇, x_c] in the run's Y, [θ, θ̇] the plant's own states Z. The law measures
// the link side, or the motor side [θ, θ̇] (Job.plant_p's last number 1). ftsmc.plants.flexible sets the Job;
// tests/flexible_oracle.py is the second implementation of this model, in Python.
//
// Included by loop.cpp after Run, Scratch and Stepped; L is the Loop (its plant services: control, config,
// joint_forces, python_disturbance, plant_model).
#pragma once

// plant_p = [K (nv), D (nv), B (nv), D_m (nv), side (1: the law measures the motor side)]; Z = [θ, θ̇]
template <class L>
struct FlexiblePlant {
  const L& loop;

  static bool check(const Run& J) {
    if (J.nz != 2 * J.nv || J.n_plant_p != 4 * J.nv + 1) return false;
    for (int64_t i = 0; i < J.nv; ++i)  // K > 0, B > 0, D, D_m >= 0 (ftsmc.plants.flexible says which, by name)
      if (!(J.plant_p[i] > 0.0 && J.plant_p[J.nv + i] >= 0.0 && J.plant_p[2 * J.nv + i] > 0.0 &&
            J.plant_p[3 * J.nv + i] >= 0.0))
        return false;
    return true;
  }

  static void attach(Scratch&, int64_t) {}  // nothing of its own per thread

  // the law's measurement: the link side y itself, or [θ, θ̇, x_c] (into S.W)
  static const double* measured(const Run& J, Scratch& S, const double* y, const double* z) {
    if (J.plant_p[4 * J.nv] == 0.0) return y;
    for (int64_t i = 0; i < J.n2; ++i) S.W[i] = z[i];
    for (int64_t i = J.n2; i < J.ny; ++i) S.W[i] = y[i];
    return S.W.data();
  }

  // one RK4 stage at time ts, link state y, motor state z: K = [q̇, q̈, ẋ_c], KZ = [θ̇, θ̈]; the torque evaluated
  // here at what the law measures (ctl) or `held` (the held command or the motor model's torque at this stage)
  bool stage(const Run& J, Scratch& S, int64_t b, double ts, const double* y, const double* z, const double* r,
             const double* d, VecX& K, VecX& KZ, bool ctl, const double* held) const {
    const int64_t nv = J.nv, n2 = J.n2;
    const double *stiff = J.plant_p, *damp = stiff + nv, *rotor = damp + nv, *motor_damp = rotor + nv;
    if (ctl && !loop.control(J, S, b, ts, measured(J, S, y, z), r)) return false;
    const double* applied = ctl ? S.TAU.data() : held;
    const double* v = y + nv;
    if (J.py_dist) d = loop.python_disturbance(J, ts, y, b);
    double* spring = S.W.data();  // the transmission's torque K (θ − q) + D (θ̇ − q̇)
    for (int64_t i = 0; i < nv; ++i) spring[i] = stiff[i] * (z[i] - y[i]) + damp[i] * (z[nv + i] - v[i]);
    L::template joint_forces<true>(J, spring, d, v, S.TAUD.data());
    const double* Q = L::config(J, y, S.Qc);
    pinocchio::aba(loop.plant_model(), S.plant, CVecMap(Q, J.nq), CVecMap(v, nv), S.TAUD,
                   pinocchio::Convention::WORLD);
    for (int64_t i = 0; i < nv; ++i) {
      K[i] = v[i];
      K[nv + i] = S.plant.ddq[i];
      KZ[i] = z[nv + i];
      KZ[nv + i] = (applied[i] - spring[i] - motor_damp[i] * z[nv + i]) / rotor[i];
    }
    for (int64_t i = n2; i < J.ny; ++i) K[i] = ctl ? S.OUT[i] : 0.0;
    return true;
  }

  bool start(const Run& J, Scratch& S, int64_t b, double t, const double* Y, const double* Z, const double* rk,
             const double* dk, bool ctl, const double* held) const {
    return stage(J, S, b, t, Y, Z, rk, dk, S.K[0], S.KZ[0], ctl, held);
  }

  Stepped step(const Run& J, Scratch& S, int64_t b, int64_t j, const double* Y, const double* Z, const double*,
               const double* held_h, const double* held_1) const {
    const int64_t ny = J.ny, n2 = J.n2, nv = J.nv, nz = J.nz, nn = 3 * nv;
    const double half = 0.5 * J.dt, c = J.dt / 6.0;
    const bool ctl = !J.zoh;
    const double* rh = J.Rh + j * nn;
    const double* dh = J.has_dist ? J.Dh + j * nv : nullptr;
    const double th = J.th[j];
    for (int s = 1; s < 4; ++s) {  // stages 1, 2 at the midpoint, 3 at the end, each from the one before
      const double h = s < 3 ? half : J.dt;
      for (int64_t i = 0; i < ny; ++i) S.Ys[i] = Y[i] + h * S.K[s - 1][i];
      for (int64_t i = 0; i < nz; ++i) S.Zs[i] = Z[i] + h * S.KZ[s - 1][i];
      const bool end = s == 3;
      if (!stage(J, S, b, end ? J.tk[j + 1] : th, S.Ys.data(), S.Zs.data(), end ? J.Rk + (j + 1) * nn : rh,
                 end ? (J.has_dist ? J.Dk + (j + 1) * nv : nullptr) : dh, S.K[s], S.KZ[s], ctl,
                 end ? held_1 : held_h))
        return {1, true, 0.0};
    }
    double big = 0.0;
    bool finite = true;
    for (int64_t i = 0; i < ny; ++i) {
      const double v = Y[i] + c * (S.K[0][i] + 2.0 * S.K[1][i] + 2.0 * S.K[2][i] + S.K[3][i]);
      S.Yn[i] = v;
      if (!std::isfinite(v))
        finite = false;
      else if (i < n2 && std::abs(v) > big)
        big = std::abs(v);
    }
    for (int64_t i = 0; i < nz; ++i) {
      const double v = Z[i] + c * (S.KZ[0][i] + 2.0 * S.KZ[1][i] + 2.0 * S.KZ[2][i] + S.KZ[3][i]);
      S.Zn[i] = v;
      if (!std::isfinite(v))
        finite = false;
      else if (std::abs(v) > big)
        big = std::abs(v);
    }
    return {0, finite, big};
  }
};
