// Work-precision of the stance integration: for the Fig. 7 period-2 gait and the Table II gait,
// the post-impact error after 1 and after n strides (20 for Fig. 7; 9 for Table II, whose
// walker fails in stride 10) against a reference (the full model on DOP853 at the tightest
// tolerance, 1e-14), against the time per stride, for tolerances 1e-4 ... 1e-12 and each path:
// the full model on DOPRI5, on DOP853, and the zero dynamics. Then tick mode (advance by
// dt = 0.01 s, zero residual) on each path, the stride in which the Table II walker fails, and
// SciPy's DOP853 on the same equations (scripts/work_precision_scipy.py) when SciPy is present.
//
//   build/bin/work_precision_bench [--quick]
//
// Times are medians over repeats of this thread's CPU time (one core; on a shared machine the
// wall time would measure the other processes); "err" is the max-norm of the post-impact state
// difference [rad, rad/s].
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <fstream>
#include <functional>
#include <string>
#include <vector>

#include "wheelgait/stride.h"

namespace wheelgait {
namespace {

struct Case {
  const char* name;
  Parameters p;
  double dtheta_minus;
  int strides;
};

struct PathSpec {
  const char* name;
  IntegrationPath path;
  StepperKind stepper;
};

constexpr PathSpec kPaths[] = {{"dopri5", IntegrationPath::kFull, StepperKind::kDopri5},
                               {"dop853", IntegrationPath::kFull, StepperKind::kDop853},
                               {"zero", IntegrationPath::kZeroDynamics, StepperKind::kDop853},
                               {"taylor", IntegrationPath::kFull, StepperKind::kTaylor}};

SimulationOptions options(const PathSpec& path, double tol) {
  SimulationOptions o;
  o.rtol = o.atol = tol;
  o.path = path.path;
  o.stepper = path.stepper;
  return o;
}

// Post-impact states after each of `n` strides (fewer if the walker fails), in one go or by
// ticks of dt.
std::vector<State> walk(const Case& c, const SimulationOptions& o, int n, double dt = 0,
                        long* ticks = nullptr, int* failed_in = nullptr) {
  const Model model(c.p);
  Walker walker(model, o);
  State post = apply_impact(model, paper_initial_state(c.p, c.dtheta_minus)).post;
  std::vector<State> out;
  for (int k = 0; k < n; ++k) {
    walker.begin_stride(post);
    if (dt > 0) {
      while (!walker.advance(dt)) ++*ticks;
      ++*ticks;
    } else {
      walker.advance(1e9);
    }
    if (!walker.result().walking()) {
      if (failed_in) *failed_in = k + 1;
      break;
    }
    post = walker.result().post;
    out.push_back(post);
  }
  return out;
}

// This thread's CPU time [s]: on a shared machine the wall time measures the other processes.
double cpu_seconds() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

double seconds_of(const std::function<void()>& f, int repeats) {
  std::vector<double> t;
  for (int i = 0; i < repeats; ++i) {
    const double t0 = cpu_seconds();
    f();
    t.push_back(cpu_seconds() - t0);
  }
  std::sort(t.begin(), t.end());
  return t[t.size() / 2];
}

double err(const std::vector<State>& a, const std::vector<State>& ref, std::size_t k) {
  if (a.size() <= k || ref.size() <= k) return NAN;
  return (a[k] - ref[k]).cwiseAbs().maxCoeff();
}

int run(bool quick) {
  Parameters table2;  // Table I with Table II's φ = 0.05, α = 0.5, T_set = 1.12842
  Parameters fig7;
  fig7.alpha = 0.55;
  fig7.T_set = 1.08752;
  const std::vector<Case> cases = {{"fig7", fig7, 1.76674, 20}, {"table2", table2, 1.5, 9}};
  const int repeats = quick ? 3 : 9;
  std::printf("%-8s %-8s %7s %11s %11s %10s %12s %11s\n", "path", "case", "tol", "err_1", "err_n",
              "rhs/stride", "us/stride", "strides/s");
  std::vector<std::vector<State>> refs;
  for (const Case& c : cases) {
    const std::vector<State> ref = walk(c, options(kPaths[1], 1e-14), c.strides);
    const std::vector<State> ref_zero = walk(c, options(kPaths[2], 1e-14), c.strides);
    std::printf(
        "# %s: reference full DOP853 at 1e-14; the zero dynamics at 1e-14 differ from it "
        "by %.2e after 1 stride, %.2e after %d\n",
        c.name, err(ref_zero, ref, 0), err(ref_zero, ref, c.strides - 1), c.strides);
    refs.push_back(ref);
    for (const PathSpec& path : kPaths) {
      for (int k = 4; k <= 12; ++k) {
        const double tol = std::pow(10.0, -k);
        const SimulationOptions o = options(path, tol);
        const std::vector<State> got = walk(c, o, c.strides);
        // Cost: the first stride, repeated.
        const Model model(c.p);
        const State post = apply_impact(model, paper_initial_state(c.p, c.dtheta_minus)).post;
        long evaluations = 0;
        const double s = seconds_of(
                             [&] {
                               for (int i = 0; i < 20; ++i) {
                                 const StrideResult r = simulate_stride(model, o, post);
                                 evaluations = r.diagnostics.rhs_evaluations;
                               }
                             },
                             repeats) /
                         20;
        std::printf("%-8s %-8s %7.0e %11.3e %11.3e %10ld %12.2f %11.0f\n", path.name, c.name, tol,
                    err(got, ref, 0), err(got, ref, c.strides - 1), evaluations, s * 1e6, 1 / s);
      }
    }
  }
  // Tick mode: dt = 0.01 s, zero residual, Table II's first stride.
  std::printf("\n%-8s %-8s %7s %11s %8s %12s %11s\n", "path", "ticks", "tol", "err_1", "ticks",
              "us/stride", "ticks/s");
  for (const PathSpec& path : kPaths) {
    for (int k = 6; k <= 12; k += 1) {
      const double tol = std::pow(10.0, -k);
      const SimulationOptions o = options(path, tol);
      long ticks = 0;
      const std::vector<State> got = walk(cases[1], o, 1, 0.01, &ticks);
      long t2 = 0;
      const double s = seconds_of(
          [&] {
            t2 = 0;
            walk(cases[1], o, 1, 0.01, &t2);
          },
          repeats);
      std::printf("%-8s %-8s %7.0e %11.3e %8ld %12.2f %11.0f\n", path.name, "dt0.01", tol,
                  err(got, refs[1], 0), ticks, s * 1e6, t2 / s);
    }
  }
  // The stride in which the Table II walker (T_set 1.12842 fixed) fails, per path and tolerance;
  // the reference fails in stride 10.
  std::printf("\n%-8s %s\n", "path", "stride of failure at tol 1e-4 ... 1e-12");
  for (const PathSpec& path : kPaths) {
    std::printf("%-8s", path.name);
    for (int k = 4; k <= 12; ++k) {
      int failed = 0;
      walk(cases[1], options(path, std::pow(10.0, -k)), 30, 0, nullptr, &failed);
      std::printf(" %d", failed);
    }
    std::printf("\n");
  }
  // SciPy's DOP853 on the same equations.
  const std::string script = std::string(WHEELGAIT_SOURCE_DIR) + "/scripts/work_precision_scipy.py";
  if (std::system("/usr/bin/python3 -c 'import scipy' >/dev/null 2>&1") != 0) {
    std::printf("\n# scipy not found: the SciPy rows are left out\n");
    return 0;
  }
  const std::string json = std::string(WHEELGAIT_BINARY_DIR) + "/work_precision_reference.json";
  std::ofstream out(json);
  out.precision(17);
  out << "[";
  for (std::size_t i = 0; i < cases.size(); ++i) {
    const Case& c = cases[i];
    const State pre = paper_initial_state(c.p, c.dtheta_minus);
    const State& a = refs[i].front();
    const State& b = refs[i].back();
    out << (i ? "," : "") << "{\"name\":\"" << c.name << "\",\"strides\":" << c.strides
        << ",\"parameters\":{\"m_H\":" << c.p.m_H << ",\"m_L\":" << c.p.m_L << ",\"a\":" << c.p.a
        << ",\"b\":" << c.p.b << ",\"g\":" << c.p.g << ",\"phi\":" << c.p.phi
        << ",\"k_p\":" << c.p.k_p << ",\"k_d\":" << c.p.k_d << ",\"alpha\":" << c.p.alpha
        << ",\"T_set\":" << c.p.T_set << "},\"pre_impact\":[" << pre[0] << "," << pre[1] << ","
        << pre[2] << "," << pre[3] << "],\"post_1\":[" << a[0] << "," << a[1] << "," << a[2] << ","
        << a[3] << "],\"post_n\":[" << b[0] << "," << b[1] << "," << b[2] << "," << b[3] << "]}";
  }
  out << "]\n";
  out.close();
  std::printf("\n");
  std::fflush(stdout);
  return std::system(("/usr/bin/python3 " + script + " " + json).c_str()) == 0 ? 0 : 1;
}

}  // namespace
}  // namespace wheelgait

int main(int argc, char** argv) {
  const bool quick = argc > 1 && std::strcmp(argv[1], "--quick") == 0;
  return wheelgait::run(quick);
}
