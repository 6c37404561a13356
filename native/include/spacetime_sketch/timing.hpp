// Stroke timing: turning the pen's recorded per-point times into the stroke parameter U.
//
// The paper parameterises a stroke by drawing time (Sec. 4.2; notes §1, §3): u_j runs from 0 at
// the first sample to 1 at the last, and uneven drawing speed becomes squash and stretch. Real pen
// timing from Blender (`delta_time`) is noisy, so it is cleaned before use (see clean_timing).
#pragma once

#include <Eigen/Core>

#include <string>

namespace sts {

// Where a stroke's parameter came from.
enum class TimingSource {
  kPen,    // the pen's delta_time, cleaned
  kIndex,  // the sample index (the paper's default): delta_time missing or degenerate
  kArcLength,  // arc length along the stroke: on request (uniform stretch, paper Sec. 4.2), or for
               // pen timing in bursts that hold most of the drawing's time (clean_timing, step 7)
};

const char* to_string(TimingSource source);

struct TimingResult {
  // #N parameters in [0, 1], non-decreasing, u(0) = 0 and u(N-1) = 1.
  Eigen::VectorXd u;
  TimingSource source = TimingSource::kIndex;
  // Why the index was used, or what cleaning did to the pen timing (human readable, one line), e.g.
  // "pen timing: first gap re-timed; speed jitter smoothed, 1 pause kept".
  std::string note;
  // Pen timing only: how many samples had their time re-estimated (bursts, first gap, disorder;
  // not the speed jitter filter of step 6, which moves nearly every sample a little).
  int samples_retimed = 0;
  // Pen timing only: how long the drawing took, in seconds, once cleaned (a long first gap
  // re-timed); 0 otherwise. What a motion lasts by default: the drawing's own duration.
  double duration = 0.0;
  // For the interface: one short sentence when the stroke is timed otherwise than by the pen's
  // times although it has them (step 7: bursts, timed by arc length), else empty.
  std::string notice;
};

// Parameterises a stroke of N >= 2 samples.
//
// points: #N by D sample positions (any space; only distances along the stroke are used).
// delta_time: #N seconds since the stroke's first sample, or empty when the stroke has none.
//
// Cleaning of pen timing, in order [R: the paper's copy gives no recipe]:
//  1. Non-finite values, or no time elapsing at all: the sample index is used instead.
//  2. Values that go down often (at a quarter of the steps or more) although none is negative are
//     per-point increments (some early Grease Pencil v3 converters stored them so): they are
//     summed. Otherwise a value below an earlier one is raised to it (disorder, jitter).
//  3. Bursts: pen events often arrive in groups sharing (nearly) one time, the window redrawing
//     meanwhile (0.15 s apart in the recorded bursty strokes, 5-12 samples a burst; 0.4-0.6 s apart
//     on a loaded machine, 50 samples a burst). The last sample of each group keeps the group's
//     time (a "knot"); the samples between two knots get times spread by arc length between them,
//     as if drawn at constant speed. "Nearly one time" is found from the steps themselves (see
//     burst_threshold in the source): ticks inside bursts and gaps between them form two classes
//     far apart, the ticks covering their segments far faster than the gaps (a stroke the drawing
//     tool simplified, its long segments taking long steps at the pen's speed, has no bursts), the
//     gaps 5% of the steps or more, or, for long bursts, 2 gaps or more and ticks of 2 ms or less
//     holding 5% of the time or less.
//  4. A long first gap: the first interval between knots is re-timed at the median speed of the
//     next intervals when its own speed differs from that by more than a factor of 2.
//  5. Bursty timing only (fewer knots than 3/4 of the samples): the time is smoothed along the
//     stroke (a Gaussian half a knot interval wide), so a lone sample processed in the middle of a
//     redraw gap does not split it into a crawl and a dash. A pause among the bursts (one segment
//     between two knots, slow or long and slow as step 6 says, not the first or last interval)
//     is kept out of it: the runs between such pauses are smoothed each on its own.
//  6. Speed jitter, all pen timing: the pen's speed from one sample to the next swings 2-7x in
//     steady recordings (event timing, not the animator's intent), and the line of action would
//     jerk at every sample. What the animator means by timing is kept:
//      - pauses: a segment between neighbouring samples that is over 10x slower than the median
//        segment (the pen held still; a segment of no length that takes time too) keeps its
//        duration exactly, and the runs between pauses are filtered each on its own;
//      - in a run, the time as a function of arc length is smoothed with a Gaussian whose
//        deviation is K = 3 median segment lengths, its ends mirrored so that the run's start and
//        end times stay. So the time of every run is kept, a constant speed stays exactly, and a
//        change of speed is kept exactly wherever it is more than 3K = 9 median segment lengths
//        from any other change (a slow half and a fast half: both speeds, away from the
//        transition, which spreads over about 2K segments either side); jitter within K
//        segments is averaged away (speeds alternating 1x and 3x come out uniform within a few
//        percent).
//     The note says so, with the number of pauses kept; samples_retimed does not count this step
//     (it moves nearly every sample a little).
//  7. Bursts holding most of the time: when the intervals between knots whose samples were spread
//     by arc length (step 3) hold more than half of the drawing's duration, little of the pen's
//     timing is left, so the stroke is timed by arc length (source kArcLength): the pauses of
//     step 6, and each segment alone between two bursts (both its ends' times the pen's; not the
//     first interval nor the last), keep their time, the rest shares what is left by arc length;
//     duration stays the drawing's, notice says so.
// Throws std::invalid_argument for fewer than 2 samples, a size mismatch, non-finite points or
// points that all coincide (whatever the timing).
TimingResult clean_timing(const Eigen::Ref<const Eigen::MatrixXd>& points,
                          const Eigen::Ref<const Eigen::VectorXd>& delta_time);

// The paper's default parameter: u_j = j / (N - 1).
Eigen::VectorXd index_parameter(Eigen::Index n);

// The parameter by arc length, u_j = (length up to sample j) / (stroke length): a window of fixed
// width then covers a fixed length of stroke, so the body keeps its length (uniform stretch).
// points: #N by D, N >= 2. Throws std::invalid_argument for fewer than 2 points, non-finite
// points or a stroke of no length.
TimingResult arc_length_parameter(const Eigen::Ref<const Eigen::MatrixXd>& points);

}  // namespace sts
