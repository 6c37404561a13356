#include "spacetime_sketch/timing.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <vector>

namespace sts {

const char* to_string(TimingSource source) {
  switch (source) {
    case TimingSource::kPen:
      return "pen";
    case TimingSource::kIndex:
      return "index";
  }
  return "?";
}

Eigen::VectorXd index_parameter(Eigen::Index n) {
  if (n < 2) throw std::invalid_argument("a stroke needs at least 2 points");
  return Eigen::VectorXd::LinSpaced(n, 0.0, 1.0);
}

namespace {

TimingResult index_result(Eigen::Index n, std::string why) {
  TimingResult r;
  r.u = index_parameter(n);
  r.source = TimingSource::kIndex;
  r.note = std::move(why);
  return r;
}

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

}  // namespace

TimingResult clean_timing(const Eigen::Ref<const Eigen::MatrixXd>& points,
                          const Eigen::Ref<const Eigen::VectorXd>& delta_time) {
  const Eigen::Index n = points.rows();
  if (n < 2) {
    std::ostringstream msg;
    msg << "a stroke needs at least 2 points, this one has " << n;
    throw std::invalid_argument(msg.str());
  }
  if (!points.allFinite()) throw std::invalid_argument("the stroke has non-finite point positions");
  if (delta_time.size() == 0) return index_result(n, "no pen timing: sample index used");
  if (delta_time.size() != n) {
    std::ostringstream msg;
    msg << "delta_time has " << delta_time.size() << " values for " << n << " points";
    throw std::invalid_argument(msg.str());
  }
  if (!delta_time.allFinite()) return index_result(n, "pen timing has non-finite values: sample index used");

  // Cumulative arc length along the samples.
  Eigen::VectorXd arc(n);
  arc(0) = 0.0;
  for (Eigen::Index j = 1; j < n; ++j) arc(j) = arc(j - 1) + (points.row(j) - points.row(j - 1)).norm();
  if (!(arc(n - 1) > 0.0)) throw std::invalid_argument("the stroke has no length: all its points coincide");

  // Step 2: monotone times.
  Eigen::VectorXd time = delta_time;
  std::ostringstream note;
  int retimed = 0;
  bool decreasing = false;
  for (Eigen::Index j = 1; j < n; ++j) decreasing = decreasing || time(j) < time(j - 1);
  if (decreasing && time.minCoeff() >= 0.0) {
    // Increments per point: the first point's own value is its offset from the stroke's start.
    for (Eigen::Index j = 1; j < n; ++j) time(j) += time(j - 1);
    time.array() -= time(0);
    note << "per-point increments summed; ";
  } else if (decreasing) {
    for (Eigen::Index j = 1; j < n; ++j) {
      if (time(j) < time(j - 1)) {
        time(j) = time(j - 1);
        ++retimed;
      }
    }
    note << "out-of-order times raised; ";
  }
  const double duration = time(n - 1) - time(0);
  if (!(duration > 1e-6)) return index_result(n, "pen timing is degenerate (no time elapses): sample index used");

  // Step 3: knots are the last samples of groups sharing (nearly) one time. "Nearly" is a quarter
  // of the mean step, so that the rule does not depend on the pen's sampling rate. (Not the
  // median step: in a bursty stroke most steps are the tiny ticks inside bursts.)
  const double same_time = 0.25 * duration / double(n - 1);
  std::vector<Eigen::Index> knots{0};
  for (Eigen::Index j = 1; j < n; ++j) {
    const bool last_of_group = (j == n - 1) || (time(j + 1) - time(j) > same_time);
    if (last_of_group && time(j) - time(knots.back()) > same_time) knots.push_back(j);
  }
  if (knots.back() != n - 1) knots.back() = n - 1;  // the stroke's end is always a knot
  if (knots.size() < 2) return index_result(n, "pen timing is degenerate (one burst): sample index used");

  // Step 4: a long (or short) first interval is re-timed at the speed of the ones after it.
  std::vector<double> knot_time(knots.size());
  for (size_t k = 0; k < knots.size(); ++k) knot_time[k] = time(knots[k]);
  if (knots.size() >= 3) {
    std::vector<double> speeds;
    for (size_t k = 1; k + 1 < knots.size() && speeds.size() < 5; ++k) {
      const double dt = knot_time[k + 1] - knot_time[k];
      speeds.push_back((arc(knots[k + 1]) - arc(knots[k])) / dt);
    }
    const double typical = median(speeds);
    const double first_len = arc(knots[1]) - arc(knots[0]);
    const double first_speed = first_len / (knot_time[1] - knot_time[0]);
    if (typical > 0.0 && first_len > 0.0 && (first_speed < 0.5 * typical || first_speed > 2.0 * typical)) {
      const double shift = (knot_time[1] - knot_time[0]) - first_len / typical;
      for (size_t k = 1; k < knots.size(); ++k) knot_time[k] -= shift;
      retimed += static_cast<int>(knots[1] - knots[0]);
      note << "first gap re-timed; ";
    }
  }

  // Spread the samples between knots by arc length.
  Eigen::VectorXd cleaned(n);
  for (size_t k = 0; k + 1 < knots.size(); ++k) {
    const Eigen::Index a = knots[k], b = knots[k + 1];
    const double len = arc(b) - arc(a);
    for (Eigen::Index j = a; j <= b; ++j) {
      const double f = len > 0.0 ? (arc(j) - arc(a)) / len : double(j - a) / double(b - a);
      cleaned(j) = knot_time[k] + f * (knot_time[k + 1] - knot_time[k]);
    }
    retimed += static_cast<int>(b - a - 1);
  }
  TimingResult r;
  r.source = TimingSource::kPen;
  r.u = (cleaned.array() - cleaned(0)) / (cleaned(n - 1) - cleaned(0));
  r.u(0) = 0.0;
  r.u(n - 1) = 1.0;
  r.samples_retimed = retimed;
  std::string text = note.str();
  if (text.size() >= 2) text.resize(text.size() - 2);
  r.note = text.empty() ? "pen timing" : "pen timing: " + text;
  return r;
}

}  // namespace sts
