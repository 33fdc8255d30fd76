// The post-impact return map P and the paper's one-dimensional map of Eq. (19).
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "invalid_value.h"
#include "wheelgait/analysis.h"

namespace wheelgait {
namespace {

using detail::check_period;
using detail::check_T_set;
using detail::invalid_value;
using detail::require;

constexpr double kInf = std::numeric_limits<double>::infinity();

}  // namespace

SectionState to_section(const State& post) { return SectionState(post[0], post[2], post[3]); }

State from_section(const SectionState& x) { return State(x[0], -x[0], x[1], x[2]); }

State paper_start_post_impact(const Model& model, double dtheta_minus) {
  if (!std::isfinite(dtheta_minus))
    throw invalid_value("dtheta_minus", dtheta_minus, "must be finite");
  const ImpactResult impact =
      apply_impact(model, paper_initial_state(model.parameters(), dtheta_minus));
  if (!impact.rear_leg_takes_off)
    throw invalid_value("dtheta_minus", dtheta_minus,
                        "the Eq. (20) impact leaves the rear leg on the ground");
  return impact.post;
}

ReturnMap::ReturnMap(const Model& model, const SimulationOptions& options)
    : model_(model), options_(options) {
  options_.validate();
}

StrideResult ReturnMap::stride(const State& post, double T_set) const {
  check_T_set(T_set);
  if (interrupt_) interrupt_();
  Walker walker(model_, options_);
  walker.begin_stride(post, T_set, model_.parameters().alpha);
  walker.advance(kInf);
  return walker.result();
}

MapResult ReturnMap::apply(const SectionState& x0, double T_set, int n) const {
  check_period(n);
  check_T_set(T_set);
  if (!x0.allFinite()) throw std::invalid_argument("section state must be finite");
  MapResult r;
  State post = from_section(x0);
  for (int k = 1; k <= n; ++k) {
    r.strides.push_back(stride(post, T_set));
    const StrideResult& s = r.strides.back();
    if (!s.walking()) {
      r.failed_stride = k;
      r.outcome = s.outcome;
      return r;
    }
    post = from_section(to_section(s.post));  // P acts on the section: θ2 = -θ1 exactly
  }
  r.ok = true;
  r.x = to_section(post);
  return r;
}

std::optional<double> ReturnMap::paper_map(double dtheta_minus, double T_set, int n,
                                           std::vector<StrideResult>* strides) const {
  check_period(n);
  check_T_set(T_set);
  const MapResult r = apply(to_section(paper_start_post_impact(model_, dtheta_minus)), T_set, n);
  if (strides) *strides = r.strides;
  if (!r.ok) return std::nullopt;
  return r.strides.back().end[2];  // θ̇1 just before the n-th landing
}

}  // namespace wheelgait
