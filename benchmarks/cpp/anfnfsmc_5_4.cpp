// A benchmark contender, not part of ftsmc: experiment 5.4 (ANFNFSMC with the paper's P1 gains on the
// two-link arm, reference D1, the paper's d(t), RK4 at dt) as one hand-written C++ loop over Pinocchio.
// The law is written here a second time, from docs/method.md (41)-(45), only to time the loop that a
// C++ programmer would write; ftsmc's laws are its numba kernels. Every step is logged (q, q̇, x_c, s,
// τ), as ftsmc logs it.
//
// usage: anfnfsmc_5_4 PLANT.txt NOMINAL.txt STEPS DT   (Pinocchio text archives, model.saveToText)
// prints: the loop's wall time [s] and the final state, 17 significant digits.
#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/serialization.hpp>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <vector>

using Vec = Eigen::VectorXd;

static double sgn(double x) { return x > 0.0 ? 1.0 : (x < 0.0 ? -1.0 : 0.0); }

static double psi_ratio(double x, double eps) {
  if (x <= eps) return x == 0.0 ? M_PI / (2.0 * eps) : std::sin(M_PI * x / (2.0 * eps)) / x;
  return 1.0 / x;
}

struct P1 {
  double alpha1 = 1.0, c1 = 1.0, r1 = 2.0, phi1 = 0.6, alpha2 = 2.0, c2 = 2.0, r2 = 2.5, phi2 = 0.6, eps = 0.01,
         delta = 0.0, lam = 1.0;
};

// a_cmd, s, x_c' at y = [q, q̇, â0, â1, â2], reference rows qd, q̇d, q̈d
static void law(const P1& p, const double* y, const double r[3][2], double* a, double* s_out, double* dxc) {
  const int n = 2;
  double sbar[2], nsb2 = 0.0, nq2 = 0.0, ndq2 = 0.0;
  for (int i = 0; i < n; ++i) {
    const double e = y[i] - r[0][i], de = y[n + i] - r[1][i], ae = std::fabs(e);
    double gam = 1.0, epow = 1.0, sge = e;
    if (ae > 1.0) {
      gam = p.r1;
      epow = std::pow(ae, p.r1 - 1.0);
      sge = std::pow(ae, p.r1) * sgn(e);
    }
    const double g = p.alpha1 * sge + de, ag = std::fabs(g), sg = sgn(g);
    const double eta = ag / p.c1 > 1.0 ? p.r1 : p.phi1, inv = 1.0 / eta, beta = std::pow(p.c1, -inv);
    const double s = e + beta * std::pow(ag, inv) * sg;
    const double varpi = ag > 0.0 ? std::pow(ag, inv - 1.0) : 0.0;
    const double as = std::fabs(s);
    const double R = (p.alpha2 * std::pow(as, p.r2) + p.c2 * std::pow(as, p.phi2)) * sgn(s);
    const double k = eta / beta;
    a[i] = r[2][i] - (k * std::pow(ag, 2.0 - inv) * sg + p.alpha1 * epow * (eta * g + gam * de) +
                      k * psi_ratio(varpi, p.eps) * R);
    sbar[i] = (beta / eta) * varpi * s;
    s_out[i] = s;
    nsb2 += sbar[i] * sbar[i];
    nq2 += y[i] * y[i];
    ndq2 += y[n + i] * y[n + i];
  }
  const double nsb = std::sqrt(nsb2), nq = std::sqrt(nq2);
  const double rho = y[2 * n] + y[2 * n + 1] * nq + y[2 * n + 2] * ndq2, w = p.lam * nsb;
  dxc[0] = w;
  dxc[1] = w * nq;
  dxc[2] = w * ndq2;
  const double den = nsb + p.delta;
  if (den > 0.0)
    for (int i = 0; i < n; ++i) a[i] -= (rho / den) * sbar[i];
}

static void reference(double t, double k, double r[3][2]) {
  const double a = std::exp(-4.0 * t), b = std::exp(-t);
  r[0][0] = 0.5 * a - 1.2 * b + k;
  r[0][1] = b - 0.5 * a + k;
  r[1][0] = -2.0 * a + 1.2 * b;
  r[1][1] = -b + 2.0 * a;
  r[2][0] = 8.0 * a - 1.2 * b;
  r[2][1] = b - 8.0 * a;
}

int main(int argc, char** argv) {
  if (argc != 5) {
    std::fprintf(stderr, "usage: %s PLANT.txt NOMINAL.txt STEPS DT\n", argv[0]);
    return 2;
  }
  pinocchio::Model plant, nominal;
  plant.loadFromText(argv[1]);
  nominal.loadFromText(argv[2]);
  pinocchio::Data dp(plant), dn(nominal);
  const long steps = std::atol(argv[3]);
  const double dt = std::atof(argv[4]);
  const P1 p;
  const int n = 2, ny = 7;
  std::vector<double> log(static_cast<size_t>(steps + 1) * (ny + 2 * n));
  double y[ny] = {2.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0}, K[4][ny], ys[ny];
  double a[n], s[n], dxc[3], r[3][2];
  Vec tau(n), taud(n);
  auto stage = [&](double t, const double* yy, double* k, bool keep) {
    reference(t, 1.25, r);
    law(p, yy, r, a, s, dxc);
    Eigen::Map<const Vec> q(yy, n), v(yy + n, n), am(a, n);
    pinocchio::rnea(nominal, dn, q, v, am);
    tau = dn.tau;
    taud[0] = tau[0] + (5.0 * std::cos(2.0 * t) + 2.0 * std::sin(2.0 * M_PI * t));
    taud[1] = tau[1] + (3.0 * std::sin(2.0 * t) + 2.0 * std::sin(M_PI * t));
    pinocchio::aba(plant, dp, q, v, taud, pinocchio::Convention::WORLD);
    for (int i = 0; i < n; ++i) {
      k[i] = yy[n + i];
      k[n + i] = dp.ddq[i];
    }
    for (int i = 0; i < 3; ++i) k[2 * n + i] = dxc[i];
    (void)keep;
  };
  const auto t0 = std::chrono::steady_clock::now();
  for (long step = 0; step <= steps; ++step) {
    const double t = step * dt, h = 0.5 * dt;
    stage(t, y, K[0], true);
    double* lg = log.data() + step * (ny + 2 * n);
    for (int i = 0; i < ny; ++i) lg[i] = y[i];
    for (int i = 0; i < n; ++i) {
      lg[ny + i] = s[i];
      lg[ny + n + i] = tau[i];
    }
    if (step == steps) break;
    for (int i = 0; i < ny; ++i) ys[i] = y[i] + h * K[0][i];
    stage(t + h, ys, K[1], false);
    for (int i = 0; i < ny; ++i) ys[i] = y[i] + h * K[1][i];
    stage(t + h, ys, K[2], false);
    for (int i = 0; i < ny; ++i) ys[i] = y[i] + dt * K[2][i];
    stage((step + 1) * dt, ys, K[3], false);
    const double c = dt / 6.0;
    for (int i = 0; i < ny; ++i) y[i] = y[i] + c * (K[0][i] + 2.0 * K[1][i] + 2.0 * K[2][i] + K[3][i]);
  }
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("%.9f", secs);
  for (int i = 0; i < ny; ++i) std::printf(" %.17g", y[i]);
  std::printf("\n");
  return 0;
}
