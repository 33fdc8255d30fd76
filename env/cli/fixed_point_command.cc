// wheelgait fixed-point: a fixed point or period-n orbit of the return map by Newton's method,
// with its multipliers (Eqs. 18-19).
#include <cmath>
#include <cstdio>
#include <string>

#include "cli/commands.h"
#include "cli/options.h"
#include "wheelgait/analysis.h"

namespace wheelgait::cli {
namespace {

// A JSON number; non-finite values become null.
std::string number(double v) {
  if (!std::isfinite(v)) return "null";
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.17g", v);
  return buffer;
}

std::string quoted(const std::string& text) {
  std::string out = "\"";
  for (char c : text) {
    if (c == '"' || c == '\\') out += '\\';
    out += (static_cast<unsigned char>(c) < 0x20) ? ' ' : c;
  }
  return out + "\"";
}

void print_json(const std::string& solve, const Orbit& orbit, const Multipliers* m,
                const std::string& multiplier_error) {
  std::string s = "{\"converged\": " + std::string(orbit.converged() ? "true" : "false");
  s += ", \"status\": " + quoted(std::string(to_string(orbit.report.status)));
  s += ", \"message\": " + quoted(orbit.report.message);
  s += ", \"solve\": " + quoted(solve) + ", \"period\": " + std::to_string(orbit.period);
  s += ", \"tset\": " + number(orbit.T_set) + ", \"dtheta_minus\": " + number(orbit.dtheta_minus);
  s += ", \"orbit\": [";
  for (size_t i = 0; i < orbit.states.size(); ++i) {
    const State& x = orbit.states[i];
    s += (i ? ", [" : "[") + number(x[0]) + ", " + number(x[1]) + ", " + number(x[2]) + ", " +
         number(x[3]) + "]";
  }
  s += "], \"periods\": [";
  for (size_t i = 0; i < orbit.periods.size(); ++i) s += (i ? ", " : "") + number(orbit.periods[i]);
  s += "], \"early_contact\": [";
  for (size_t i = 0; i < orbit.early_contact.size(); ++i)
    s += std::string(i ? ", " : "") + (orbit.early_contact[i] ? "true" : "false");
  s += "], \"multipliers\": [";
  if (m) {
    for (size_t i = 0; i < m->eigenvalues.size(); ++i)
      s += (i ? ", [" : "[") + number(m->eigenvalues[i].real()) + ", " +
           number(m->eigenvalues[i].imag()) + "]";
  }
  s += "], \"multiplier_1d\": " + (m && m->multiplier_1d ? number(*m->multiplier_1d) : "null");
  s += ", \"spectral_radius\": " + (m ? number(m->spectral_radius) : "null");
  s += ", \"stable\": " + std::string(m && m->stable ? "true" : "false");
  if (!multiplier_error.empty()) s += ", \"multiplier_error\": " + quoted(multiplier_error);
  s += ", \"residual\": " + number(orbit.report.residual);
  s += ", \"iterations\": " + std::to_string(orbit.report.iterations) + "}\n";
  std::fputs(s.c_str(), stdout);
}

void print_text(const std::string& solve, const Orbit& orbit, const Multipliers* m,
                const std::string& multiplier_error) {
  const NewtonReport& r = orbit.report;
  std::printf("solve %s, period %d: %s after %d iterations, residual %.3g (%s)\n", solve.c_str(),
              orbit.period, std::string(to_string(r.status)).c_str(), r.iterations, r.residual,
              r.message.c_str());
  std::printf("T_set = %.12f s", orbit.T_set);
  if (!orbit.periods.empty())
    std::printf(", stance rate before the last landing = %.12f rad/s", orbit.dtheta_minus);
  std::printf("\n");
  std::printf("%4s %15s %15s %15s %15s %11s %5s\n", "k", "theta1", "theta2", "dtheta1", "dtheta2",
              "period", "early");
  for (size_t i = 0; i < orbit.states.size(); ++i) {
    const State& x = orbit.states[i];
    std::printf("%4zu %15.10f %15.10f %15.10f %15.10f", i, x[0], x[1], x[2], x[3]);
    if (i < orbit.periods.size())
      std::printf(" %11.8f %5s", orbit.periods[i], orbit.early_contact[i] ? "yes" : "no");
    std::printf("\n");
  }
  if (m) {
    std::printf("multipliers (eigenvalues of DP^%d):", orbit.period);
    for (const std::complex<double>& mu : m->eigenvalues)
      std::printf("  %.8g%+.8gi (|%.6g|)", mu.real(), mu.imag(), std::abs(mu));
    std::printf("\n");
    if (m->multiplier_1d)
      std::printf("multiplier_1d (Eq. 19, d theta-dot-minus' / d theta-dot-minus) = %.8g\n",
                  *m->multiplier_1d);
    else
      std::printf("multiplier_1d: not defined (a stride lands before T_set)\n");
    std::printf("%s (spectral radius %.6g)\n", m->stable ? "stable" : "unstable",
                m->spectral_radius);
  } else if (!multiplier_error.empty()) {
    std::printf("multipliers: %s\n", multiplier_error.c_str());
  }
}

}  // namespace

int fixed_point(int argc, char** argv) {
  ModelOptions model_options;
  std::string solve = "state";
  int period = 1;
  std::vector<double> guess;
  bool has_guess = false, json = false;
  double dtheta_minus = 1.5;
  NewtonOptions newton;
  OptionParser parser(
      "fixed-point",
      "Finds a fixed point (or a period-N orbit) of the post-impact return map P on\n"
      "(theta1, dtheta1, dtheta2) by damped Newton steps with a central-difference Jacobian, and\n"
      "its multipliers: the eigenvalues of DP^N and the paper's Eq. (19) multiplier along\n"
      "theta-dot-minus. --solve state: the state at the given --tset, from --guess or from the\n"
      "impact of the Eq. (20) start at --dtheta-minus. --solve tset: the T_set (from the --tset\n"
      "guess) at which the Eq. (20) start at --dtheta-minus returns to itself (Table II).\n"
      "Exit code 0 when Newton converged, 1 when it did not (the report says why).");
  model_options.add_to(&parser);
  parser.add_string("solve", &solve, "state|tset (default state)");
  parser.add_int("period", &period, "orbit period N >= 1 (default 1)");
  parser.add_list("guess", &guess, 3, &has_guess, "post-impact guess theta1,dtheta1,dtheta2");
  parser.add_double("dtheta-minus", &dtheta_minus, "pre-impact leg rate of Eq. (20) [rad/s] (1.5)");
  parser.add_int("settle", &newton.settle_strides, "strides of P before Newton (default 0)");
  parser.add_double("newton-tol", &newton.tolerance, "residual tolerance (default 1e-12)");
  parser.add_double("fd-step", &newton.fd_step, "finite-difference step (default 1e-6)");
  parser.add_int("max-iter", &newton.max_iterations, "Newton iterations (default 40)");
  parser.add_flag("json", &json, "print one JSON object");
  if (!parser.parse(argc, argv)) return 0;
  model_options.finish();
  if (solve != "state" && solve != "tset")
    throw UsageError("--solve: expected state or tset, got '" + solve + "'");
  if (period < 1) throw UsageError("--period must be >= 1");
  if (solve == "tset" && (has_guess || parser.given("settle")))
    throw UsageError("--guess and --settle apply to --solve state only");
  if (has_guess && parser.given("dtheta-minus"))
    throw UsageError("--guess and --dtheta-minus are exclusive");
  try {
    newton.validate();
  } catch (const std::invalid_argument& e) {
    throw UsageError(e.what());
  }

  const Model model(model_options.params);
  const ReturnMap map(model, model_options.sim);
  const double T_set = model_options.params.T_set;
  Orbit orbit;
  if (solve == "tset") {
    orbit = find_orbit_tset(map, dtheta_minus, T_set, period, newton);
  } else {
    const SectionState x0 = has_guess ? SectionState(guess[0], guess[1], guess[2])
                                      : to_section(paper_start_post_impact(model, dtheta_minus));
    orbit = find_orbit(map, x0, T_set, period, newton);
  }
  Multipliers multipliers;
  const Multipliers* m = nullptr;
  std::string multiplier_error;
  if (orbit.converged()) {
    try {
      multipliers = orbit_multipliers(map, orbit, newton.fd_step);
      m = &multipliers;
    } catch (const std::runtime_error& e) {
      multiplier_error = e.what();
    }
  }
  if (json) {
    print_json(solve, orbit, m, multiplier_error);
  } else {
    print_text(solve, orbit, m, multiplier_error);
  }
  std::fflush(stdout);
  return orbit.converged() ? 0 : 1;
}

}  // namespace wheelgait::cli
