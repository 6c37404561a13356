#include "spacetime_sketch/key_fit.hpp"

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <set>
#include <stdexcept>
#include <string>
#include <utility>

namespace sts {

namespace {

// The cubic Hermite basis at s in [0, 1], the slope terms already multiplied by the interval h.
struct HermiteBasis {
  double va, vb, ma, mb;  // weights of the start value, end value, start slope and end slope
};

HermiteBasis hermite_basis(double s, double h) {
  const double r = 1.0 - s;
  return {(1.0 + 2.0 * s) * r * r, s * s * (3.0 - 2.0 * s), h * s * r * r, -h * s * s * r};
}

void check_keys(const BezierKeys& keys) {
  const auto k = static_cast<Eigen::Index>(keys.frames.size());
  if (k == 0) throw std::invalid_argument("the keys are empty");
  if (keys.value.rows() != k || keys.slope.rows() != k || keys.slope.cols() != keys.value.cols()) {
    throw std::invalid_argument("the keys' values and slopes need one row per key frame and the same channels");
  }
  if (keys.frames.front() != 0) throw std::invalid_argument("the first key must be at frame index 0");
  for (size_t j = 1; j < keys.frames.size(); ++j) {
    if (keys.frames[j] <= keys.frames[j - 1]) throw std::invalid_argument("the key frames must strictly increase");
  }
}

// Refinement state: the key frames as a linked list over frame indices, the curve, the errors, and
// per segment (named by its first key) its normal-equation contribution and its worst frame.
class Fitter {
 public:
  // Per thread, the F by C matrices of the last fit, reused by the next one (kept while small).
  struct Scratch {
    Channels slope, recon, rhs_a, rhs_b;
  };
  static Scratch& scratch() {
    thread_local Scratch s;
    return s;
  }
  static constexpr Eigen::Index kKeptSize = Eigen::Index(1) << 20;  // doubles per matrix (8 MB)

  Fitter(const Eigen::Ref<const Channels>& dense, const KeyFitError& error, double tolerance, bool keep_reconstruction)
      : dense_(dense),
        keep_reconstruction_(keep_reconstruction),
        error_(error),
        tolerance_(tolerance),
        frames_(static_cast<int>(dense.rows())),
        prev_(static_cast<size_t>(frames_), -1),
        next_(static_cast<size_t>(frames_), -1),
        // Rows of slope_ and seg_rhs_* are written (at keys and segment starts) before they are
        // read: left uninitialised.
        slope_(scratch().slope),
        recon_(scratch().recon),
        error_at_(Eigen::VectorXd::Zero(frames_)),
        seg_aa_(Eigen::VectorXd::Zero(frames_)),
        seg_ab_(Eigen::VectorXd::Zero(frames_)),
        seg_bb_(Eigen::VectorXd::Zero(frames_)),
        seg_rhs_a_(scratch().rhs_a),
        seg_rhs_b_(scratch().rhs_b),
        seg_worst_frame_(static_cast<size_t>(frames_), -1),
        seg_worst_error_(static_cast<size_t>(frames_), 0.0) {
    // recon_'s key rows are the dense ones (set as keys are made), the others evaluated.
    for (Channels* m : {&slope_, &recon_, &seg_rhs_a_, &seg_rhs_b_}) m->resize(frames_, dense.cols());
  }

  ~Fitter() {
    for (Channels* m : {&slope_, &recon_, &seg_rhs_a_, &seg_rhs_b_}) {
      if (m->size() > kKeptSize) m->resize(0, 0);
    }
  }

  KeyFitResult run(std::vector<int> initial) {
    std::sort(initial.begin(), initial.end());
    initial.erase(std::unique(initial.begin(), initial.end()), initial.end());
    for (size_t j = 0; j < initial.size(); ++j) {
      const int f = initial[j];
      if (j > 0) prev_[static_cast<size_t>(f)] = initial[j - 1];
      if (j + 1 < initial.size()) next_[static_cast<size_t>(f)] = initial[j + 1];
    }
    for (int f : initial) recon_.row(f) = dense_.row(f);
    for (size_t j = 0; j + 1 < initial.size(); ++j) accumulate_segment(initial[j]);
    for (int f : initial) solve_slope(f);
    for (size_t j = 0; j + 1 < initial.size(); ++j) evaluate_segment(initial[j]);
    measure(0, frames_ - 1);
    for (size_t j = 0; j + 1 < initial.size(); ++j) update_worst(initial[j]);

    while (!worst_.empty()) {
      const int a = worst_.begin()->second;
      insert(a, seg_worst_frame_[static_cast<size_t>(a)]);
    }
    return result();
  }

 private:
  int prev(int f) const { return prev_[static_cast<size_t>(f)]; }
  int next(int f) const { return next_[static_cast<size_t>(f)]; }

  // Inserts key p inside segment [a, b]: new segments [a, p] and [p, b], new slopes at a, p and b,
  // the curve and its error again over the four segments touching them, [prev(a), next(b)].
  void insert(int a, int p) {
    const int b = next(a);
    forget_worst(a);
    prev_[static_cast<size_t>(p)] = a;
    next_[static_cast<size_t>(p)] = b;
    next_[static_cast<size_t>(a)] = p;
    prev_[static_cast<size_t>(b)] = p;
    recon_.row(p) = dense_.row(p);
    accumulate_segment(a);
    accumulate_segment(p);
    solve_slope(a);
    solve_slope(p);
    solve_slope(b);
    const int lo = prev(a) >= 0 ? prev(a) : a;
    const int hi = next(b) >= 0 ? next(b) : b;
    for (int s = lo; s < hi; s = next(s)) evaluate_segment(s);
    measure(lo, hi);
    for (int s = lo; s < hi; s = next(s)) {
      forget_worst(s);
      update_worst(s);
    }
  }

  // The normal-equation terms of segment [a, next(a)] for its two slopes, values fixed at the keys.
  void accumulate_segment(int a) {
    const int b = next(a);
    const double h = b - a;
    double aa = 0.0, ab = 0.0, bb = 0.0;
    auto rhs_a = seg_rhs_a_.row(a);
    auto rhs_b = seg_rhs_b_.row(a);
    rhs_a.setZero();
    rhs_b.setZero();
    for (int f = a + 1; f < b; ++f) {
      const HermiteBasis w = hermite_basis((f - a) / h, h);
      aa += w.ma * w.ma;
      ab += w.ma * w.mb;
      bb += w.mb * w.mb;
      residual_ = dense_.row(f) - w.va * dense_.row(a) - w.vb * dense_.row(b);
      rhs_a += w.ma * residual_;
      rhs_b += w.mb * residual_;
    }
    seg_aa_(a) = aa;
    seg_ab_(a) = ab;
    seg_bb_(a) = bb;
  }

  // Key i's slope: least squares over its two segments with the slopes of l = prev(i), i and
  // r = next(i) free (unknowns 0, 1, 2). Where the frames leave some slopes undetermined (a
  // neighbour one or two frames away), the solution nearest to the secant slopes:
  //   m = s + A^+ (b - A s),  so  m_i = g . b + q . s,  g = row 1 of A^+, q = row 1 of (I - A A^+),
  // A the 3 by 3 normal matrix (the same for every channel), b the right-hand sides, s the secants.
  void solve_slope(int i) {
    const int l = prev(i), r = next(i);
    if (l < 0 && r < 0) {  // a single frame
      slope_.row(i).setZero();
      return;
    }
    Eigen::Matrix3d a = Eigen::Matrix3d::Zero();
    if (l >= 0) {
      a(0, 0) += seg_aa_(l);
      a(0, 1) += seg_ab_(l);
      a(1, 1) += seg_bb_(l);
    }
    if (r >= 0) {
      a(1, 1) += seg_aa_(i);
      a(1, 2) += seg_ab_(i);
      a(2, 2) += seg_bb_(i);
    }
    a(1, 0) = a(0, 1);
    a(2, 1) = a(1, 2);
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eigen(a);
    const Eigen::Vector3d lambda = eigen.eigenvalues();
    const Eigen::Matrix3d& v = eigen.eigenvectors();
    const double floor = kRankTolerance * std::max(lambda.maxCoeff(), 0.0);
    Eigen::Vector3d g = Eigen::Vector3d::Zero(), q = Eigen::Vector3d::Zero();
    for (int k = 0; k < 3; ++k) {
      if (lambda(k) > floor) {
        g += (v(1, k) / lambda(k)) * v.col(k);
      } else {
        q += v(1, k) * v.col(k);
      }
    }
    const int from = l >= 0 ? l : i, to = r >= 0 ? r : i;
    auto out = slope_.row(i);
    out = (q(1) / (to - from)) * (dense_.row(to) - dense_.row(from));
    if (l >= 0) {
      out += g(0) * seg_rhs_a_.row(l) + g(1) * seg_rhs_b_.row(l);
      out += (q(0) / (i - l)) * (dense_.row(i) - dense_.row(l));
    }
    if (r >= 0) {
      out += g(1) * seg_rhs_a_.row(i) + g(2) * seg_rhs_b_.row(i);
      out += (q(2) / (r - i)) * (dense_.row(r) - dense_.row(i));
    }
  }

  void evaluate_segment(int a) {
    const int b = next(a);
    const double h = b - a;
    for (int f = a + 1; f < b; ++f) {
      const HermiteBasis w = hermite_basis((f - a) / h, h);
      recon_.row(f) = w.va * dense_.row(a) + w.vb * dense_.row(b) + w.ma * slope_.row(a) + w.mb * slope_.row(b);
    }
  }

  void measure(int lo, int hi) {
    const Eigen::VectorXd e = error_(lo, recon_.middleRows(lo, hi - lo + 1));
    ++calls_;
    frames_measured_ += hi - lo + 1;
    if (e.size() != hi - lo + 1) {
      throw std::invalid_argument("the key fit's error callback returned " + std::to_string(e.size()) +
                                  " values for " + std::to_string(hi - lo + 1) + " frames");
    }
    for (Eigen::Index j = 0; j < e.size(); ++j) {
      if (!(e(j) >= 0.0) || !std::isfinite(e(j))) {
        throw std::invalid_argument("the key fit's error callback returned a negative or non-finite error at frame " +
                                    std::to_string(lo + j));
      }
    }
    error_at_.segment(lo, e.size()) = e;
  }

  void forget_worst(int a) {
    if (seg_worst_error_[static_cast<size_t>(a)] > tolerance_) worst_.erase({-seg_worst_error_[static_cast<size_t>(a)], a});
    seg_worst_error_[static_cast<size_t>(a)] = 0.0;
    seg_worst_frame_[static_cast<size_t>(a)] = -1;
  }

  // The worst frame strictly inside segment [a, next(a)] (the earliest of equals); key frames are
  // exact and never refined.
  void update_worst(int a) {
    const int b = next(a);
    double worst = 0.0;
    int at = -1;
    for (int f = a + 1; f < b; ++f) {
      if (error_at_(f) > worst) {
        worst = error_at_(f);
        at = f;
      }
    }
    seg_worst_error_[static_cast<size_t>(a)] = worst;
    seg_worst_frame_[static_cast<size_t>(a)] = at;
    if (worst > tolerance_) worst_.insert({-worst, a});
  }

  KeyFitResult result() {
    KeyFitResult out;
    for (int f = 0; f >= 0; f = next(f)) out.keys.frames.push_back(f);
    const auto k = static_cast<Eigen::Index>(out.keys.frames.size());
    out.keys.value.resize(k, dense_.cols());
    out.keys.slope.resize(k, dense_.cols());
    for (Eigen::Index j = 0; j < k; ++j) {
      out.keys.value.row(j) = dense_.row(out.keys.frames[static_cast<size_t>(j)]);
      out.keys.slope.row(j) = slope_.row(out.keys.frames[static_cast<size_t>(j)]);
    }
    if (keep_reconstruction_) out.reconstruction = recon_;
    out.error = std::move(error_at_);
    out.max_error = out.error.maxCoeff();
    out.error_calls = calls_;
    out.error_frames = frames_measured_;
    return out;
  }

  // Eigenvalues of the normal matrix below this fraction of the largest count as zero.
  static constexpr double kRankTolerance = 1e-12;

  const Eigen::Ref<const Channels>& dense_;
  const bool keep_reconstruction_;
  const KeyFitError& error_;
  const double tolerance_;
  const int frames_;
  std::vector<int> prev_, next_;
  Channels& slope_;  // at key rows
  Channels& recon_;  // the keys' curves at every frame
  Eigen::VectorXd error_at_;
  // Per segment, by its first key: the normal terms (sums of products of the slope weights) and
  // right-hand sides for its start and end slopes.
  Eigen::VectorXd seg_aa_, seg_ab_, seg_bb_;
  Channels &seg_rhs_a_, &seg_rhs_b_;
  std::vector<int> seg_worst_frame_;
  std::vector<double> seg_worst_error_;
  // Segments with a frame above tolerance, worst first, then the earliest: (-error, first key).
  std::set<std::pair<double, int>> worst_;
  Eigen::RowVectorXd residual_;
  int calls_ = 0;
  int frames_measured_ = 0;
};

}  // namespace

Channels evaluate_hermite(const BezierKeys& keys, int frame_count) {
  check_keys(keys);
  if (keys.frames.back() != frame_count - 1) {
    throw std::invalid_argument("the last key must be at frame index " + std::to_string(frame_count - 1));
  }
  Channels out(frame_count, keys.value.cols());
  for (size_t j = 0; j < keys.frames.size(); ++j) {
    const auto row = static_cast<Eigen::Index>(j);
    const int a = keys.frames[j];
    out.row(a) = keys.value.row(row);
    if (j + 1 == keys.frames.size()) break;
    const int b = keys.frames[j + 1];
    const double h = b - a;
    for (int f = a + 1; f < b; ++f) {
      const HermiteBasis w = hermite_basis((f - a) / h, h);
      out.row(f) = w.va * keys.value.row(row) + w.vb * keys.value.row(row + 1) + w.ma * keys.slope.row(row) +
                   w.mb * keys.slope.row(row + 1);
    }
  }
  return out;
}

BezierHandles handles(const BezierKeys& keys) {
  check_keys(keys);
  const auto k = static_cast<Eigen::Index>(keys.frames.size());
  BezierHandles out;
  out.left_frame.resize(k);
  out.right_frame.resize(k);
  out.left_value.resize(k, keys.value.cols());
  out.right_value.resize(k, keys.value.cols());
  for (Eigen::Index j = 0; j < k; ++j) {
    const double f = keys.frames[static_cast<size_t>(j)];
    double dl = j > 0 ? f - keys.frames[static_cast<size_t>(j - 1)] : 0.0;
    double dr = j + 1 < k ? keys.frames[static_cast<size_t>(j + 1)] - f : 0.0;
    if (j == 0) dl = k > 1 ? dr : 1.0;
    if (j + 1 == k) dr = dl;
    out.left_frame(j) = f - dl / 3.0;
    out.right_frame(j) = f + dr / 3.0;
    out.left_value.row(j) = keys.value.row(j) - (dl / 3.0) * keys.slope.row(j);
    out.right_value.row(j) = keys.value.row(j) + (dr / 3.0) * keys.slope.row(j);
  }
  return out;
}

KeyFitResult fit_keys(const Eigen::Ref<const Channels>& dense, const KeyFitError& error, double tolerance,
                      const KeyFitOptions& options) {
  if (dense.rows() < 1 || dense.cols() < 1) throw std::invalid_argument("the key fit needs at least one frame and one channel");
  if (!dense.allFinite()) throw std::invalid_argument("the channels to fit keys to have non-finite values");
  if (!(tolerance >= 0.0)) throw std::invalid_argument("the key fit's tolerance must be 0 or more");
  if (!error) throw std::invalid_argument("the key fit needs an error callback");
  const int frames = static_cast<int>(dense.rows());
  std::vector<int> initial{0, frames - 1};
  for (int f : options.forced_frames) {
    if (f < 0 || f >= frames) {
      throw std::invalid_argument("forced key frame " + std::to_string(f) + " lies outside 0 .. " + std::to_string(frames - 1));
    }
    initial.push_back(f);
  }
  return Fitter(dense, error, tolerance, options.keep_reconstruction).run(std::move(initial));
}

KeyFitError channel_max_abs_error(const Eigen::Ref<const Channels>& dense) {
  using View = Eigen::Map<const Channels, 0, Eigen::OuterStride<>>;
  const View view(dense.data(), dense.rows(), dense.cols(), Eigen::OuterStride<>(dense.outerStride()));
  return [view](int first, const Eigen::Ref<const Channels>& block) -> Eigen::VectorXd {
    return (block - view.middleRows(first, block.rows())).cwiseAbs().rowwise().maxCoeff();
  };
}

}  // namespace sts
