// wheelgait rollout: walk strides and print one line (or JSON object) per stride.
#include <cstdio>
#include <fstream>
#include <memory>
#include <string>

#include "cli/commands.h"
#include "cli/options.h"

namespace wheelgait::cli {
namespace {

void print_json(int stride, const StrideResult& r, double distance) {
  const StrideDiagnostics& g = r.diagnostics;
  const State& s = r.walking() ? r.post : r.end;
  std::printf(
      "{\"stride\": %d, \"outcome\": \"%s\", \"period\": %.12g, \"theta1\": %.12g, "
      "\"theta2\": %.12g, \"dtheta1\": %.12g, \"dtheta2\": %.12g, \"fz_min\": %.10g, "
      "\"fz_max\": %.10g, \"t_fz_min\": %.10g, \"u_max\": %.10g, \"fx_fz_max\": %.10g, "
      "\"hip_work\": %.10g, \"step_length\": %.10g, \"distance\": %.10g, "
      "\"early_contact\": %s, \"rhs_evaluations\": %ld, \"steps\": %d}\n",
      stride, std::string(to_string(r.outcome)).c_str(), g.period, s[0], s[1], s[2], s[3], g.fz_min,
      g.fz_max, g.t_fz_min, g.u_max, g.fx_fz_max, g.hip_work, g.step_length, distance,
      g.early_contact ? "true" : "false", g.rhs_evaluations, g.steps);
}

void print_row(int stride, const StrideResult& r) {
  const StrideDiagnostics& g = r.diagnostics;
  const State& s = r.walking() ? r.post : r.end;
  if (stride == 1)
    std::printf("%6s  %-14s %9s %11s %11s %11s %11s %9s %9s %5s\n", "stride", "outcome", "period",
                "theta1", "theta2", "dtheta1", "dtheta2", "fz_min", "u_max", "early");
  // "%6d  %-14s %9.6f %11.7f %11.7f %11.7f %11.7f %9.4f %9.4f %5s\n", without printf.
  std::string line;
  line.reserve(120);
  append_padded(&line, std::to_string(stride), 6);
  line += "  ";
  append_padded(&line, std::string(to_string(r.outcome)), 14, true);
  line += ' ';
  append_fixed(&line, g.period, 9, 6);
  for (int i = 0; i < 4; ++i) {
    line += ' ';
    append_fixed(&line, s[i], 11, 7);
  }
  line += ' ';
  append_fixed(&line, g.fz_min, 9, 4);
  line += ' ';
  append_fixed(&line, g.u_max, 9, 4);
  line += ' ';
  append_padded(&line, g.early_contact ? "yes" : "no", 5);
  line += '\n';
  std::fwrite(line.data(), 1, line.size(), stdout);
}

}  // namespace

int rollout(int argc, char** argv) {
  ModelOptions model_options;
  double dtheta_minus = 1.5;
  std::vector<double> start;
  bool has_state = false, json = false;
  int strides = 10;
  std::string trace_path;
  double trace_interval = 0.01;
  OptionParser parser(
      "rollout",
      "Walks strides from the paper's Eq. (20) start (hip locked, both legs at dtheta-minus, just\n"
      "before impact) or from a post-impact state, and prints each stride: its outcome and the\n"
      "post-impact state after it (for a failed stride, the state where it failed).");
  model_options.add_to(&parser);
  parser.add_double("dtheta-minus", &dtheta_minus, "pre-impact leg rate of Eq. (20) [rad/s] (1.5)");
  parser.add_list("state", &start, 4, &has_state,
                  "post-impact start theta1,theta2,dtheta1,dtheta2 instead of Eq. (20)");
  parser.add_int("strides", &strides, "number of strides (default 10)");
  parser.add_string("trace", &trace_path, "write (t, q, dq, u, Fx, Fz) samples to this CSV");
  parser.add_double("trace-interval", &trace_interval, "trace sampling interval [s] (0.01)");
  parser.add_flag("json", &json, "one JSON object per stride, one per line");
  if (!parser.parse(argc, argv)) return 0;
  if (has_state && parser.given("dtheta-minus"))
    throw UsageError("--state and --dtheta-minus are exclusive");
  if (!(trace_interval > 0)) throw UsageError("--trace-interval must be > 0");
  model_options.finish();
  if (!trace_path.empty()) model_options.sim.record_interval = trace_interval;

  const Model model(model_options.params);
  State post;
  double distance = 0;
  if (has_state) {
    post = State(start[0], start[1], start[2], start[3]);
  } else {
    const ImpactResult first =
        apply_impact(model, paper_initial_state(model.parameters(), dtheta_minus));
    if (!first.rear_leg_takes_off) {
      std::fprintf(stderr,
                   "wheelgait rollout: the Eq. (20) impact leaves the rear leg on the "
                   "ground (dz+ = %g)\n",
                   first.rear_tip_dz);
      return 1;
    }
    post = first.post;
    distance = first.step_length;
  }
  std::unique_ptr<std::ofstream> trace;
  if (!trace_path.empty()) {
    trace = std::make_unique<std::ofstream>(trace_path);
    if (!*trace) throw UsageError("--trace: cannot write '" + trace_path + "'");
    *trace << "time,stride,x,z,theta1,theta2,dx,dz,dtheta1,dtheta2,u,Fx,Fz\n";
    trace->precision(12);
  }
  Walker walker(model, model_options.sim);
  double time = 0;
  for (int k = 1; k <= strides; ++k) {
    walker.begin_stride(post, distance);
    walker.advance(std::numeric_limits<double>::infinity());
    const StrideResult& r = walker.result();
    if (trace) {
      for (const TraceSample& s : walker.trace())
        *trace << time + s.t << ',' << k << ',' << s.q[0] << ',' << s.q[1] << ',' << s.q[2] << ','
               << s.q[3] << ',' << s.dq[0] << ',' << s.dq[1] << ',' << s.dq[2] << ',' << s.dq[3]
               << ',' << s.u << ',' << s.Fx << ',' << s.Fz << '\n';
    }
    time += r.diagnostics.period;
    if (r.walking()) distance += r.diagnostics.step_length;
    if (json) {
      print_json(k, r, distance);
    } else {
      print_row(k, r);
    }
    if (!r.walking()) break;
    post = r.post;
  }
  std::fflush(stdout);
  return 0;
}

}  // namespace wheelgait::cli
