#include "cli/options.h"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <sstream>

namespace wheelgait::cli {

OptionParser::OptionParser(std::string command, std::string summary)
    : command_(std::move(command)), summary_(std::move(summary)) {}

void OptionParser::add_double(const std::string& name, double* target, const std::string& help) {
  options_.push_back({name, "X", help, true,
                      [name, target](const std::string& v) { *target = parse_double(name, v); }});
}

void OptionParser::add_int(const std::string& name, int* target, const std::string& help) {
  options_.push_back({name, "N", help, true, [name, target](const std::string& v) {
                        char* end = nullptr;
                        const long n = std::strtol(v.c_str(), &end, 10);
                        if (v.empty() || *end != '\0' || n < 0 || n > 1000000000)
                          throw UsageError("--" + name +
                                           ": expected a non-negative integer, got '" + v + "'");
                        *target = static_cast<int>(n);
                      }});
}

void OptionParser::add_string(const std::string& name, std::string* target,
                              const std::string& help) {
  options_.push_back({name, "S", help, true, [target](const std::string& v) { *target = v; }});
}

void OptionParser::add_flag(const std::string& name, bool* target, const std::string& help) {
  options_.push_back({name, "", help, false, [target](const std::string&) { *target = true; }});
}

void OptionParser::add_list(const std::string& name, std::vector<double>* target, size_t size,
                            bool* given, const std::string& help) {
  options_.push_back({name, "A,B,...", help, true, [=](const std::string& v) {
                        std::vector<double> values = parse_list(name, v);
                        if (values.size() != size)
                          throw UsageError("--" + name + ": expected " + std::to_string(size) +
                                           " comma-separated numbers, got " +
                                           std::to_string(values.size()));
                        *target = values;
                        *given = true;
                      }});
}

bool OptionParser::parse(int argc, char** argv) {
  for (int i = 1; i < argc; ++i) {
    std::string arg = argv[i];
    if (arg == "--help" || arg == "-h") {
      std::fputs(help().c_str(), stdout);
      return false;
    }
    if (arg.rfind("--", 0) != 0) throw UsageError("unexpected argument '" + arg + "'");
    std::string name = arg.substr(2), value;
    bool has_value = false;
    if (const size_t eq = name.find('='); eq != std::string::npos) {
      value = name.substr(eq + 1);
      name = name.substr(0, eq);
      has_value = true;
    }
    const Option* option = nullptr;
    for (const Option& o : options_)
      if (o.name == name) option = &o;
    if (!option) throw UsageError("unknown option --" + name + " (try --help)");
    if (option->takes_value && !has_value) {
      if (i + 1 >= argc) throw UsageError("--" + name + " needs a value");
      value = argv[++i];
    } else if (!option->takes_value && has_value) {
      throw UsageError("--" + name + " takes no value");
    }
    option->set(value);
    given_.push_back(name);
  }
  return true;
}

bool OptionParser::given(const std::string& name) const {
  for (const std::string& g : given_)
    if (g == name) return true;
  return false;
}

std::string OptionParser::help() const {
  std::ostringstream out;
  out << "usage: wheelgait " << command_ << " [options]\n\n" << summary_ << "\n\noptions:\n";
  for (const Option& o : options_) {
    std::string left = "  --" + o.name + (o.takes_value ? " " + o.metavar : "");
    if (left.size() < 26) left.resize(26, ' ');
    out << left << " " << o.help << "\n";
  }
  out << "  --help                     this text\n";
  return out.str();
}

double parse_double(const std::string& option, const std::string& text) {
  char* end = nullptr;
  const double v = std::strtod(text.c_str(), &end);
  if (text.empty() || *end != '\0' || !std::isfinite(v))
    throw UsageError("--" + option + ": expected a finite number, got '" + text + "'");
  return v;
}

std::vector<double> parse_list(const std::string& option, const std::string& text) {
  std::vector<double> values;
  std::stringstream in(text);
  std::string item;
  while (std::getline(in, item, ',')) values.push_back(parse_double(option, item));
  if (!text.empty() && text.back() == ',') throw UsageError("--" + option + ": trailing comma");
  return values;
}

void ModelOptions::add_to(OptionParser* parser) {
  Parameters& p = params;
  parser->add_double("phi", &p.phi, "slope angle [rad] (default 0.05)");
  parser->add_double("alpha", &p.alpha, "hip angle at impact [rad] (default 0.5)");
  parser->add_double("tset", &p.T_set, "settling time T_set [s] (default 1.12842)");
  parser->add_double("mH", &p.m_H, "hip mass [kg] (default 1)");
  parser->add_double("mL", &p.m_L, "leg mass [kg] (default 0.5)");
  parser->add_double("a", &p.a, "tip to leg mass [m] (default 0.5)");
  parser->add_double("b", &p.b, "leg mass to hip [m] (default 0.5)");
  parser->add_double("g", &p.g, "gravity [m/s^2] (default 9.81)");
  parser->add_double("kp", &p.k_p, "proportional gain [1/s^2] (default 2500)");
  parser->add_double("kd", &p.k_d, "derivative gain [1/s] (default 100)");
  parser->add_string("gait", &gait, "wheel|normal (default wheel)");
  parser->add_string("controller", &controller, "baseline|none (default baseline)");
  parser->add_string("early-contact", &early_contact,
                     "impact|fail (default " + early_contact + ")");
  parser->add_string("lift-off", &lift_off, "fail|ignore (default " + lift_off + ")");
  parser->add_double("tol", &tol, "integrator rtol = atol (default 1e-10)");
  parser->add_double("mu", &sim.mu, "friction coefficient for the slip check, 0 = off");
  parser->add_double("t-max", &sim.t_max, "stride timeout [s] (default 10)");
  parser->add_flag("refine-extremes", &refine_extremes,
                   "locate max |u|, |Fx/Fz| and Fz (default: from the samples)");
  parser->add_flag("sampled-extremes", &sampled_extremes,
                   "extremes from the samples (the default; kept for older scripts)");
}

void ModelOptions::finish() {
  try {
    params.gait = parse_gait(gait);
    params.controller = parse_controller(controller);
    sim.early_contact = parse_early_contact_policy(early_contact);
    sim.lift_off = parse_lift_off_policy(lift_off);
    sim.rtol = sim.atol = tol;
    if (refine_extremes && sampled_extremes)
      throw std::invalid_argument("--refine-extremes and --sampled-extremes contradict");
    // Diagnostics by need: the outcomes depend only on the located Fz minima (issue 18).
    sim.refine_extremes = refine_extremes;
    params.validate();
    sim.validate();
  } catch (const std::invalid_argument& e) {
    throw UsageError(e.what());
  }
}

void append_fixed(std::string* out, double v, int width, int precision) {
  char buffer[128];
  const std::to_chars_result r =
      std::to_chars(buffer, buffer + sizeof buffer, v, std::chars_format::fixed, precision);
  if (r.ec != std::errc()) {  // too long for the buffer (|v| beyond about 1e100): printf itself
    const int n = std::snprintf(nullptr, 0, "%*.*f", width, precision, v);
    std::string text(static_cast<size_t>(n) + 1, '\0');
    std::snprintf(text.data(), text.size(), "%*.*f", width, precision, v);
    text.resize(static_cast<size_t>(n));
    *out += text;
    return;
  }
  append_padded(out, std::string(buffer, r.ptr), width);
}

void append_padded(std::string* out, const std::string& s, int width, bool left) {
  const int pad = width - static_cast<int>(s.size());
  if (!left && pad > 0) out->append(static_cast<size_t>(pad), ' ');
  *out += s;
  if (left && pad > 0) out->append(static_cast<size_t>(pad), ' ');
}

}  // namespace wheelgait::cli
