#include "spacetime_sketch/timing.hpp"

#include <algorithm>
#include <cmath>
#include <iomanip>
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
    case TimingSource::kArcLength:
      return "arc length";
  }
  return "?";
}

Eigen::VectorXd index_parameter(Eigen::Index n) {
  if (n < 2) throw std::invalid_argument("a stroke needs at least 2 points");
  return Eigen::VectorXd::LinSpaced(n, 0.0, 1.0);
}

TimingResult arc_length_parameter(const Eigen::Ref<const Eigen::MatrixXd>& points) {
  const Eigen::Index n = points.rows();
  if (n < 2) throw std::invalid_argument("a stroke needs at least 2 points");
  if (!points.allFinite()) throw std::invalid_argument("the stroke has non-finite point positions");
  TimingResult r;
  r.u.resize(n);
  r.u(0) = 0.0;
  for (Eigen::Index j = 1; j < n; ++j) r.u(j) = r.u(j - 1) + (points.row(j) - points.row(j - 1)).norm();
  if (!(r.u(n - 1) > 0.0)) throw std::invalid_argument("the stroke has no length: all its points coincide");
  r.u /= r.u(n - 1);
  r.u(n - 1) = 1.0;
  r.source = TimingSource::kArcLength;
  r.note = "arc length";
  return r;
}

namespace {

// y(x) by linear interpolation over x (non-decreasing), clamped at the ends.
double sample_linear(const Eigen::VectorXd& x, const Eigen::VectorXd& y, double at) {
  const Eigen::Index n = x.size();
  if (at <= x(0)) return y(0);
  if (at >= x(n - 1)) return y(n - 1);
  const Eigen::Index j = std::upper_bound(x.data(), x.data() + n, at) - x.data();
  const double dx = x(j) - x(j - 1);
  return dx > 0.0 ? y(j - 1) + (y(j) - y(j - 1)) * (at - x(j - 1)) / dx : y(j);
}

TimingResult index_result(Eigen::Index n, std::string why) {
  TimingResult r;
  r.u = index_parameter(n);
  r.source = TimingSource::kIndex;
  r.note = std::move(why);
  return r;
}

// The largest step between two samples that still counts as "the same time" (a burst).
//
// Pen events that queue while the window redraws arrive together: their steps are ticks (zero or
// a millisecond), and the real time passes in the few large gaps between bursts. So the steps
// (the first, often a long wait, left out) are split in two classes on a log scale (Otsu's
// method). The threshold lies between the classes when they lie far apart (means 8x or more),
// the lower class moves the pen fast (its steps cover their lengths at kBurstSpeedRatio times the
// speed of the upper class's, or more: a stroke the drawing tool simplified has long steps too,
// but over long segments, at the pen's speed), and the pattern is one of bursts:
//  - the upper class is no rarity (5% of the steps or more: a single pause in steady drawing is
//    not a burst pattern), or
//  - the bursts are long (a loaded machine, a redraw every 0.4-0.6 s: 50 samples a burst, the
//    gaps 2% of the steps): 2 gaps or more, the lower class's steps ticks (median
//    kTickSeconds or less) that hold kTickShare of the time or less.
// Otherwise only exact ties count as the same time.
constexpr double kBurstSpeedRatio = 8.0;
// Step 7: the share of the drawing's time held by bursts above which it is timed by arc length.
constexpr double kBurstShare = 0.5;
constexpr double kTickSeconds = 0.002;
constexpr double kTickShare = 0.05;

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

double burst_threshold(const Eigen::VectorXd& time, const Eigen::VectorXd& arc, double duration) {
  const double tie = 1e-9 * duration;
  std::vector<double> logs;
  for (Eigen::Index j = 2; j < time.size(); ++j) {
    const double dt = time(j) - time(j - 1);
    if (dt > tie) logs.push_back(std::log(dt));
  }
  const size_t steps = static_cast<size_t>(std::max<Eigen::Index>(time.size() - 2, 0));
  if (logs.size() < 2) return tie;
  std::sort(logs.begin(), logs.end());
  const size_t m = logs.size();
  std::vector<double> prefix(m + 1, 0.0);
  for (size_t k = 0; k < m; ++k) prefix[k + 1] = prefix[k] + logs[k];
  double best = -1.0;
  size_t split = 0;
  for (size_t k = 1; k < m; ++k) {
    const double mu0 = prefix[k] / double(k), mu1 = (prefix[m] - prefix[k]) / double(m - k);
    const double between = double(k) * double(m - k) * (mu1 - mu0) * (mu1 - mu0);
    if (between > best) {
      best = between;
      split = k;
    }
  }
  const double mu0 = prefix[split] / double(split), mu1 = (prefix[m] - prefix[split]) / double(m - split);
  const double threshold = std::exp(0.5 * (logs[split - 1] + logs[split]));
  if (mu1 - mu0 < std::log(8.0)) return tie;  // not far apart
  // The two classes' time, length and (lower) steps, ties counted in the lower one.
  double lower_time = 0.0, lower_length = 0.0, upper_time = 0.0, upper_length = 0.0;
  std::vector<double> ticks;
  for (Eigen::Index j = 2; j < time.size(); ++j) {
    const double dt = time(j) - time(j - 1), len = arc(j) - arc(j - 1);
    if (dt > threshold) {
      upper_time += dt;
      upper_length += len;
    } else {
      lower_time += dt;
      lower_length += len;
      ticks.push_back(dt);
    }
  }
  const bool fast = lower_length * upper_time >= kBurstSpeedRatio * upper_length * lower_time && lower_length > 0.0;
  if (!fast) return tie;
  const size_t gaps = m - split;
  const bool upper_is_common = 20 * gaps >= steps;
  const bool long_bursts = gaps >= 2 && median(ticks) <= kTickSeconds && lower_time <= kTickShare * (lower_time + upper_time);
  return (upper_is_common || long_bursts) ? threshold : tie;
}

// A non-decreasing function f of arc length, sampled at arc (non-decreasing), convolved with a
// Gaussian of deviation sigma (arc-length units). Ends are mirrored oddly (f(-x) = 2 f(0) - f(x),
// and so at the far end, again and again where the Gaussian reaches past both), so f keeps its end
// values, stays non-decreasing, and a linear f stays as it is.
Eigen::VectorXd smooth_along(const Eigen::VectorXd& arc, const Eigen::VectorXd& f, double sigma) {
  const Eigen::Index n = arc.size();
  const double length = arc(n - 1);
  if (!(sigma > 1e-9 * length)) return f;
  const Eigen::Index grid = std::clamp<Eigen::Index>(static_cast<Eigen::Index>(8.0 * length / sigma), 64, 8192);
  const double h = length / double(grid - 1);
  auto sample = [&](double a) {  // f by linear interpolation in arc, odd mirrors outside [0, length]
    // The mirrored f repeats every 2 lengths, rising by 2 (f(end) - f(0)) each time.
    const double period = std::floor(a / (2.0 * length)), r = a - 2.0 * length * period;
    const double base = r <= length ? sample_linear(arc, f, r) : 2.0 * f(n - 1) - sample_linear(arc, f, 2.0 * length - r);
    return base + 2.0 * period * (f(n - 1) - f(0));
  };
  const Eigen::Index reach = static_cast<Eigen::Index>(std::ceil(3.0 * sigma / h));
  std::vector<double> weights(static_cast<size_t>(2 * reach + 1));
  double total = 0.0;
  for (Eigen::Index k = -reach; k <= reach; ++k) {
    const double x = double(k) * h / sigma;
    total += weights[static_cast<size_t>(k + reach)] = std::exp(-0.5 * x * x);
  }
  // f on the grid and reach points beyond each end, sampled once (ext[i] is f at (i - reach) h),
  // then convolved.
  std::vector<double> ext(static_cast<size_t>(grid + 2 * reach));
  for (Eigen::Index i = 0; i < grid + 2 * reach; ++i) ext[static_cast<size_t>(i)] = sample(double(i - reach) * h);
  Eigen::VectorXd grid_f(grid);
  for (Eigen::Index g = 0; g < grid; ++g) {
    double acc = 0.0;
    const double* at = ext.data() + g;  // at[k + reach] = f((g + k) h)
    for (Eigen::Index k = -reach; k <= reach; ++k) acc += weights[static_cast<size_t>(k + reach)] * at[k + reach];
    grid_f(g) = acc / total;
  }
  Eigen::VectorXd out(n);
  const Eigen::VectorXd grid_arc = Eigen::VectorXd::LinSpaced(grid, 0.0, length);
  for (Eigen::Index j = 0; j < n; ++j) out(j) = sample_linear(grid_arc, grid_f, arc(j));
  out(0) = f(0);
  out(n - 1) = f(n - 1);
  return out;
}

// Step 6's constants: the Gaussian's deviation in median segment lengths (the smallest whole
// number with which the recorded steady strokes need 4x fewer keys than frames, with a margin:
// 2 gives 66-67 key frames of 250 on loops2_steady, 3 gives 56-57, the limit being 62), and how many
// times slower than the median a segment is to be a pause.
constexpr double kJitterSegments = 3.0;
constexpr double kPauseSpeedRatio = 10.0;
// A pen held still whose samples the drawing tool dropped (Blender 5.2 simplifies a stroke as it
// ends: the still samples go, and the pause's time lands on one segment that still moves): a
// segment is a pause too when it lasts kPauseSeconds or more, kPauseDurations times the median
// segment's duration or more, and is kSlowPauseRatio times slower than the median or more, but for
// the stroke's first and last segments (the recorded steady loops end on a segment 3x slower that is
// no pause; 5.2's pen held still 0.8 s on a loaded machine: a segment 3x slower, 7x the median's time). Jitter never lasts that
// long (a sample is a few hundredths of a second).
constexpr double kPauseSeconds = 0.25;
constexpr double kPauseDurations = 5.0;
constexpr double kSlowPauseRatio = 2.5;
// An interval between two bursts this many times the usual one holds a pause at its start.
constexpr double kHeldGapRatio = 2.5;

// Step 6 (see timing.hpp): the pen's sample-to-sample speed jitter removed, pauses kept.
//
// time: non-decreasing times at the samples; arc: their cumulative arc length. A segment between
// neighbouring samples is a pause when its speed is below 1/kPauseSpeedRatio of the median speed
// of the segments that move (a segment of no length that takes time is one too), or when it lasts
// long and is slow (kPauseSeconds, kPauseDurations, kSlowPauseRatio): pauses keep their
// durations exactly. Between pauses, each run of segments has its time, as a function of arc
// length, smoothed with a Gaussian of deviation sigma (smooth_along: the run's end times stay, and
// so does a constant speed): the speed is averaged over a few segments' length, while the time of
// the run, and any change of speed that lasts longer than the Gaussian's reach (3 sigma), stay.
// *pause_at: per segment (index j - 1 for the segment ending at sample j), whether it is a pause.
Eigen::VectorXd remove_speed_jitter(const Eigen::VectorXd& arc, const Eigen::VectorXd& time, int* pauses,
                                    std::vector<bool>* pause_at, const std::vector<bool>* held = nullptr) {
  const Eigen::Index n = arc.size();
  *pauses = 0;
  pause_at->assign(static_cast<size_t>(n - 1), false);
  std::vector<double> speeds, lengths, durations;
  for (Eigen::Index j = 1; j < n; ++j) {
    const double len = arc(j) - arc(j - 1), dt = time(j) - time(j - 1);
    if (len > 0.0 && dt > 0.0) speeds.push_back(len / dt);
    if (len > 0.0) lengths.push_back(len);
    if (dt > 0.0) durations.push_back(dt);
  }
  if (speeds.empty()) return time;
  const double typical = median(speeds), slow = typical / kPauseSpeedRatio, sigma = kJitterSegments * median(lengths);
  const double long_pause = std::max(kPauseSeconds, kPauseDurations * median(durations));
  auto is_pause = [&](Eigen::Index j) {
    const double len = arc(j) - arc(j - 1), dt = time(j) - time(j - 1);
    if (held != nullptr && (*held)[static_cast<size_t>(j - 1)]) return true;  // (a pause held before a burst)
    // (the long and slow rule not on the stroke's first and last segments: the pen's touch-down and
    // release, seen late on a loaded machine, as the recorded steady loops end)
    const bool inner = j > 1 && j < n - 1;
    return len < slow * dt || (inner && dt >= long_pause && len * kSlowPauseRatio <= typical * dt);
  };
  Eigen::VectorXd out = time;
  Eigen::Index start = 0;  // the first sample of the current run
  for (Eigen::Index j = 1; j <= n; ++j) {
    const bool pause = j < n && is_pause(j);
    if (j < n && !pause) continue;
    const Eigen::Index count = j - start;  // the run is samples start .. j - 1
    if (count >= 3 && arc(j - 1) > arc(start)) {
      const Eigen::VectorXd run_arc = arc.segment(start, count).array() - arc(start);
      out.segment(start, count) = smooth_along(run_arc, time.segment(start, count), sigma);
    }
    if (pause) {
      ++*pauses;
      (*pause_at)[static_cast<size_t>(j - 1)] = true;
    }
    start = j;
  }
  return out;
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
  // Cumulative arc length along the samples.
  Eigen::VectorXd arc(n);
  arc(0) = 0.0;
  for (Eigen::Index j = 1; j < n; ++j) arc(j) = arc(j - 1) + (points.row(j) - points.row(j - 1)).norm();
  if (!(arc(n - 1) > 0.0)) throw std::invalid_argument("the stroke has no length: all its points coincide");

  if (delta_time.size() == 0) return index_result(n, "no pen timing: sample index used");
  if (delta_time.size() != n) {
    std::ostringstream msg;
    msg << "delta_time has " << delta_time.size() << " values for " << n << " points";
    throw std::invalid_argument(msg.str());
  }
  if (!delta_time.allFinite()) return index_result(n, "pen timing has non-finite values: sample index used");

  // Step 2: monotone times.
  Eigen::VectorXd time = delta_time;
  std::ostringstream note;
  int retimed = 0;
  Eigen::Index decreases = 0;
  for (Eigen::Index j = 1; j < n; ++j) decreases += time(j) < time(j - 1) ? 1 : 0;
  const bool decreasing = decreases > 0;
  // Increments go up and down all along; cumulative times with jitter go down only now and then.
  if (decreasing && time.minCoeff() >= 0.0 && 4 * decreases >= n - 1) {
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

  // Step 3: knots are the last samples of groups sharing (nearly) one time.
  const double same_time = burst_threshold(time, arc, duration);
  std::vector<Eigen::Index> knots{0};
  for (Eigen::Index j = 1; j < n; ++j) {
    const bool last_of_group = (j == n - 1) || (time(j + 1) - time(j) > same_time);
    if (last_of_group && time(j) > time(knots.back())) knots.push_back(j);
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

  // A pause before a burst (in a stroke with bursts): bursts come at the machine's redraw rate, so an interval between two
  // bursts much longer than the usual one (kHeldGapRatio times the median, by a pause's length or
  // more; not the first interval nor the last) is the pen held still, then moving again: no event
  // came while it was still. The extra time is held at the burst's first segment (the pen's move
  // resumes from where it stopped), and the burst's samples share the usual interval by arc length;
  // that segment is a pause for steps 5 and 6 (Blender 5.2 drops a still pen's samples: the pause
  // may also be one segment alone between two bursts, the same rule).
  std::vector<double> held(knots.size(), 0.0);  // per knot interval: the pause held at its start
  if (knots.size() >= 4 && knots.size() < static_cast<size_t>(n) * 3 / 4) {  // (bursts: step 5's test)
    std::vector<double> intervals;
    for (size_t k = 1; k + 2 < knots.size(); ++k) intervals.push_back(knot_time[k + 1] - knot_time[k]);
    const double usual = median(intervals);
    for (size_t k = 1; k + 2 < knots.size(); ++k) {
      const double dt = knot_time[k + 1] - knot_time[k];
      if (usual > 0.0 && dt > kHeldGapRatio * usual && dt - usual >= kPauseSeconds) held[k] = dt - usual;
    }
  }

  // Spread the samples between knots by arc length (after the pause a burst holds at its start).
  Eigen::VectorXd cleaned(n);
  for (size_t k = 0; k + 1 < knots.size(); ++k) {
    const Eigen::Index a = knots[k], b = knots[k + 1];
    const double len = arc(b) - arc(a);
    const double from = knot_time[k] + held[k];
    for (Eigen::Index j = a; j <= b; ++j) {
      const double f = len > 0.0 ? (arc(j) - arc(a)) / len : double(j - a) / double(b - a);
      cleaned(j) = j == a ? knot_time[k] : from + f * (knot_time[k + 1] - from);
    }
    retimed += static_cast<int>(b - a - 1);
  }
  // Step 5: where bursts were found (fewer knots than 3/4 of the samples), smooth the time along
  // the stroke over about half a knot interval, so that a sample processed alone in the middle of
  // a redraw gap does not split that gap into a crawl and a dash.
  // (Step 6 then removes the jitter left, in bursty and steady timing alike.)
  // A pause among bursts (one segment between two knots, as slow or as long and slow as step 6's
  // pauses, measured against the knot intervals; not the first interval nor the last, whose times
  // are a wait and the pen's release seen at the next redraw) is left out of this smoothing, which
  // would spread its time over the bursts around it: each run between such pauses is smoothed on
  // its own.
  if (knots.size() < static_cast<size_t>(n) * 3 / 4) {
    std::vector<double> knot_arcs, knot_speeds, knot_durations;
    for (size_t k = 0; k + 1 < knots.size(); ++k) {
      const double len = arc(knots[k + 1]) - arc(knots[k]), dt = knot_time[k + 1] - knot_time[k];
      knot_arcs.push_back(len);
      if (len > 0.0 && dt > 0.0) knot_speeds.push_back(len / dt);
      if (dt > 0.0) knot_durations.push_back(dt);
    }
    const double typical = median(knot_speeds);
    const double long_pause = std::max(kPauseSeconds, kPauseDurations * median(knot_durations));
    Eigen::VectorXd smoothed = cleaned;
    Eigen::Index start = 0;  // the first sample of the current run
    for (size_t k = 0; k < knots.size(); ++k) {
      const bool last = k + 1 == knots.size();
      bool pause = false;
      if (k > 0 && k + 2 < knots.size() && knots[k + 1] - knots[k] == 1) {
        const double len = arc(knots[k + 1]) - arc(knots[k]), dt = knot_time[k + 1] - knot_time[k];
        pause = len * kPauseSpeedRatio < typical * dt || (dt >= long_pause && len * kSlowPauseRatio <= typical * dt);
      }
      const bool held_pause = !last && held[k] > 0.0;  // (a pause held before a burst: its first segment)
      if (!last && !pause && !held_pause) continue;
      const Eigen::Index end = knots[k];  // the run is samples start .. end
      if (end - start >= 2 && arc(end) > arc(start)) {
        const Eigen::VectorXd run_arc = arc.segment(start, end - start + 1).array() - arc(start);
        smoothed.segment(start, end - start + 1) =
            smooth_along(run_arc, cleaned.segment(start, end - start + 1), 0.5 * median(knot_arcs));
      }
      if (pause) start = knots[k + 1];
      if (held_pause) start = knots[k] + 1;
    }
    cleaned = smoothed;
    note << "bursts smoothed; ";
  }
  // Step 6: the speed's jitter from sample to sample removed; pauses kept.
  int pauses = 0;
  std::vector<bool> pause_at;
  std::vector<bool> held_segment(static_cast<size_t>(n - 1), false);  // (the segments holding them)
  for (size_t k = 0; k + 1 < knots.size(); ++k) {
    if (held[k] > 0.0) held_segment[static_cast<size_t>(knots[k])] = true;
  }
  cleaned = remove_speed_jitter(arc, cleaned, &pauses, &pause_at, &held_segment);
  for (Eigen::Index j = 1; j < n; ++j) cleaned(j) = std::max(cleaned(j), cleaned(j - 1));  // rounding

  // Step 7: bursts that hold most of the drawing's time leave little of the pen's timing: within
  // each burst the time was spread by arc length, so the stroke is timed by arc length throughout
  // (pauses keep their time), and the result says so.
  double burst_time = 0.0;
  int bursts = 0;
  for (size_t k = 0; k + 1 < knots.size(); ++k) {
    if (knots[k + 1] - knots[k] >= 2) {
      burst_time += knot_time[k + 1] - knot_time[k];
      ++bursts;
    }
  }
  const double knot_span = knot_time.back() - knot_time.front();
  const double burst_share = knot_span > 0.0 ? burst_time / knot_span : 0.0;
  TimingResult r;
  r.source = TimingSource::kPen;
  r.samples_retimed = retimed;
  r.duration = cleaned(n - 1) - cleaned(0);
  if (burst_share > kBurstShare) {
    // What keeps its time: the pauses of step 6, and each segment alone between two bursts (not
    // the first interval, a wait, nor the last, the pen's release seen at the next redraw): both
    // its ends' times are the pen's, nothing spread (a pause whose still samples Blender 5.2
    // dropped is such a segment). The rest shares what time is left by arc length.
    std::vector<double> kept(static_cast<size_t>(n - 1), -1.0);  // per segment: its time, or -1
    for (size_t k = 1; k + 2 < knots.size(); ++k) {
      if (knots[k + 1] - knots[k] == 1) kept[static_cast<size_t>(knots[k])] = knot_time[k + 1] - knot_time[k];
    }
    for (Eigen::Index j = 1; j < n; ++j) {
      if (pause_at[static_cast<size_t>(j - 1)] && kept[static_cast<size_t>(j - 1)] < 0.0) {
        kept[static_cast<size_t>(j - 1)] = cleaned(j) - cleaned(j - 1);
      }
    }
    double kept_time = 0.0, moving_length = 0.0;
    for (Eigen::Index j = 1; j < n; ++j) {
      if (kept[static_cast<size_t>(j - 1)] >= 0.0) {
        kept_time += kept[static_cast<size_t>(j - 1)];
      } else {
        moving_length += arc(j) - arc(j - 1);
      }
    }
    const double moving_time = r.duration - kept_time;
    if (moving_length > 0.0 && moving_time > 0.0) {
      Eigen::VectorXd even(n);
      even(0) = 0.0;
      for (Eigen::Index j = 1; j < n; ++j) {
        const double own = kept[static_cast<size_t>(j - 1)];
        even(j) = even(j - 1) + (own >= 0.0 ? own : (arc(j) - arc(j - 1)) * moving_time / moving_length);
      }
      r.source = TimingSource::kArcLength;
      r.u = even / even(n - 1);
      r.u(0) = 0.0;
      r.u(n - 1) = 1.0;
      r.samples_retimed = static_cast<int>(n - 2);
      const int percent = static_cast<int>(std::lround(100.0 * burst_share));
      std::ostringstream words;
      words << "pen timing in bursts (" << bursts << (bursts == 1 ? " burst holds " : " bursts hold ") << percent
            << "% of the drawing's time): timed by arc length";
      if (pauses > 0) words << ", " << pauses << (pauses == 1 ? " pause" : " pauses") << " kept";
      r.note = words.str();
      std::ostringstream notice;
      notice << "Timed by arc length: the pen's times came in bursts (" << percent << "% of the drawing's "
             << std::setprecision(2) << r.duration << " s)";
      r.notice = notice.str();
      return r;
    }
  }

  note << "speed jitter smoothed";
  if (pauses > 0) note << ", " << pauses << (pauses == 1 ? " pause" : " pauses") << " kept";
  note << "; ";
  r.u = (cleaned.array() - cleaned(0)) / (cleaned(n - 1) - cleaned(0));
  r.u(0) = 0.0;
  r.u(n - 1) = 1.0;
  std::string text = note.str();
  if (text.size() >= 2) text.resize(text.size() - 2);
  r.note = text.empty() ? "pen timing" : "pen timing: " + text;
  return r;
}

}  // namespace sts
