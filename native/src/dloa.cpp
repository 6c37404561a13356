#include "spacetime_sketch/dloa.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <sstream>
#include <stdexcept>

namespace sts {

namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kTwoPi = 2.0 * std::numbers::pi;

// atan(x) for |x| <= 0.2 by its odd series to x^21: the error is below 0.2^23 / 23 < 4e-18.
double small_atan(double x) {
  static constexpr double kInverseOdd[] = {1.0,        1.0 / 3.0,  1.0 / 5.0,  1.0 / 7.0,
                                           1.0 / 9.0,  1.0 / 11.0, 1.0 / 13.0, 1.0 / 15.0,
                                           1.0 / 17.0, 1.0 / 19.0, 1.0 / 21.0};
  const double x2 = x * x;
  double sum = kInverseOdd[10];
  for (int k = 9; k >= 0; --k) sum = kInverseOdd[k] - x2 * sum;
  return x * sum;
}

// (cos x, sin x) for |x| <= 0.2 by their series to x^16 and x^17 (errors below 0.2^18 / 18!).
void small_cos_sin(double x, double* c, double* s) {
  static constexpr double kCos[] = {1.0, -1.0 / 2, 1.0 / 24, -1.0 / 720, 1.0 / 40320, -1.0 / 3628800,
                                    1.0 / 479001600, -1.0 / 87178291200.0, 1.0 / 20922789888000.0};
  static constexpr double kSin[] = {1.0, -1.0 / 6, 1.0 / 120, -1.0 / 5040, 1.0 / 362880, -1.0 / 39916800,
                                    1.0 / 6227020800.0, -1.0 / 1307674368000.0, 1.0 / 355687428096000.0};
  const double x2 = x * x;
  double cs = kCos[8], sn = kSin[8];
  for (int k = 7; k >= 0; --k) {
    cs = kCos[k] + x2 * cs;
    sn = kSin[k] + x2 * sn;
  }
  *c = cs;
  *s = x * sn;
}

double smoothstep(double x) {
  x = std::clamp(x, 0.0, 1.0);
  return x * x * (3.0 - 2.0 * x);
}

void check_parameters(const Eigen::VectorXd& s) {
  if (s.size() < 2) throw std::invalid_argument("a line needs at least 2 parameters along it");
  for (Eigen::Index k = 0; k < s.size(); ++k) {
    if (!(s(k) >= 0.0 && s(k) <= 1.0) || (k > 0 && !(s(k) > s(k - 1)))) {
      throw std::invalid_argument("line parameters must increase within [0, 1]");
    }
  }
}

}  // namespace

Points2 PolarLine::points() const {
  Points2 p(angle.size() + 1, 2);
  p.row(0) = root.transpose();
  const bool known = direction.rows() == angle.size();
  for (Eigen::Index j = 0; j < angle.size(); ++j) {
    const Eigen::RowVector2d d = known ? Eigen::RowVector2d(direction.row(j))
                                       : Eigen::RowVector2d(std::cos(angle(j)), std::sin(angle(j)));
    p.row(j + 1) = p.row(j) + length(j) * d;
  }
  return p;
}

PolarLine PolarLine::from_points(const Points2& points) {
  if (points.rows() < 2) throw std::invalid_argument("a line needs at least 2 points");
  if (!points.allFinite()) throw std::invalid_argument("a line has non-finite points");
  const Eigen::Index m = points.rows() - 1;
  PolarLine line;
  line.root = points.row(0).transpose();
  line.angle.resize(m);
  line.length.resize(m);
  line.direction.resize(m, 2);
  const double* p = points.data();  // row-major: x0 y0 x1 y1 ...
  double* angle = line.angle.data();
  double* length = line.length.data();
  double* dir = line.direction.data();
  // Zero-length segments take the previous real segment's angle (before the first real one: the
  // first real one's). Each further angle is the previous one plus the turn between the two
  // directions, atan2(cross, dot) in (-π, π]: so the angles come out unwrapped. On a drawn line
  // that turn is small, and a short series is exact and much cheaper than atan2.
  Eigen::Index first_real = -1;
  Eigen::Index previous_real = -1;
  for (Eigen::Index j = 0; j < m; ++j) {
    const double dx = p[2 * j + 2] - p[2 * j], dy = p[2 * j + 3] - p[2 * j + 1];
    const double len = std::sqrt(dx * dx + dy * dy);
    length[j] = len;
    if (len > 0.0) {
      const double inverse = 1.0 / len;
      const double ux = dx * inverse, uy = dy * inverse;
      dir[2 * j] = ux;
      dir[2 * j + 1] = uy;
      if (first_real < 0) {
        first_real = j;
        angle[j] = std::atan2(uy, ux);
        for (Eigen::Index k = 0; k < j; ++k) {  // the zero-length segments before it
          angle[k] = angle[j];
          dir[2 * k] = ux;
          dir[2 * k + 1] = uy;
        }
      } else {
        const double px = dir[2 * previous_real], py = dir[2 * previous_real + 1];
        const double cross = px * uy - py * ux, dot = px * ux + py * uy;
        const double turn = (dot > 0.0 && std::abs(cross) <= 0.2 * dot) ? small_atan(cross / dot) : std::atan2(cross, dot);
        angle[j] = angle[j - 1] + turn;
      }
      previous_real = j;
    } else if (first_real >= 0) {
      angle[j] = angle[j - 1];
      dir[2 * j] = dir[2 * j - 2];
      dir[2 * j + 1] = dir[2 * j - 1];
    }
  }
  if (first_real < 0) {  // no length at all: pointing along x̄
    line.angle.setZero();
    line.direction.col(0).setOnes();
    line.direction.col(1).setZero();
  }
  return line;
}

Vec2 PolarLine::centre_of_mass() const {
  // Walk the line once: no points array (this runs at every frame of a trajectory correction).
  const bool known = direction.rows() == angle.size();
  double total = 0.0;
  Vec2 at = root, sum = Vec2::Zero();
  for (Eigen::Index j = 0; j < angle.size(); ++j) {
    const Vec2 d = known ? Vec2(direction(j, 0), direction(j, 1)) : Vec2(std::cos(angle(j)), std::sin(angle(j)));
    const Vec2 next = at + length(j) * d;
    sum += length(j) * 0.5 * (at + next);
    total += length(j);
    at = next;
  }
  return total > 0.0 ? Vec2(sum / total) : root;
}

void PolarLine::unwrap_to(const PolarLine& reference) {
  if (reference.segments() != segments()) throw std::invalid_argument("lines to unwrap differ in segment count");
  if (segments() == 0) return;
  // The shift that brings the length-weighted mean angle nearest to the reference's.
  double weight = 0.0, diff = 0.0;
  for (Eigen::Index j = 0; j < segments(); ++j) {
    const double w = length(j) + reference.length(j) + 1e-300;
    diff += w * (reference.angle(j) - angle(j));
    weight += w;
  }
  angle.array() += kTwoPi * std::round(diff / weight / kTwoPi);
}

Points2 points_at_fractions(const Points2& polyline, const Eigen::VectorXd& s) {
  const Eigen::Index n = polyline.rows();
  if (n < 2) throw std::invalid_argument("a polyline needs at least 2 points");
  Eigen::VectorXd arc(n);
  arc(0) = 0.0;
  for (Eigen::Index j = 1; j < n; ++j) arc(j) = arc(j - 1) + (polyline.row(j) - polyline.row(j - 1)).norm();
  Points2 out(s.size(), 2);
  const double total = arc(n - 1);
  Eigen::Index j = 1;
  for (Eigen::Index k = 0; k < s.size(); ++k) {
    if (!(total > 0.0)) {
      out.row(k) = polyline.row(0);
      continue;
    }
    const double a = std::clamp(s(k), 0.0, 1.0) * total;
    if (k > 0 && s(k) < s(k - 1)) j = 1;  // queries are usually increasing: walk, else restart
    while (j < n - 1 && arc(j) < a) ++j;
    const double seg = arc(j) - arc(j - 1);
    const double f = seg > 0.0 ? std::clamp((a - arc(j - 1)) / seg, 0.0, 1.0) : 1.0;
    out.row(k) = (1.0 - f) * polyline.row(j - 1) + f * polyline.row(j);
  }
  return out;
}

PolarLine blend(const PolarLine& a, const PolarLine& b, double w) {
  if (a.segments() != b.segments()) throw std::invalid_argument("lines to blend differ in segment count");
  if (w <= 0.0) return a;
  if (w >= 1.0) return b;
  PolarLine b_near = b;
  b_near.unwrap_to(a);
  PolarLine out;
  out.root = (1.0 - w) * a.root + w * b_near.root;
  out.angle = (1.0 - w) * a.angle + w * b_near.angle;
  out.length = (1.0 - w) * a.length + w * b_near.length;
  if (a.direction.rows() == a.segments()) {
    // Keep the directions cached: a's turned by w (θ_b - θ_a), by series where that is small.
    out.direction.resize(a.segments(), 2);
    for (Eigen::Index j = 0; j < a.segments(); ++j) {
      const double turn = w * (b_near.angle(j) - a.angle(j));
      double c, sn;
      if (std::abs(turn) <= 0.2) {
        small_cos_sin(turn, &c, &sn);
      } else {
        c = std::cos(turn);
        sn = std::sin(turn);
      }
      const double x = a.direction(j, 0), y = a.direction(j, 1);
      out.direction(j, 0) = c * x - sn * y;
      out.direction(j, 1) = sn * x + c * y;
    }
  }
  return out;
}

// --- Path following ---------------------------------------------------------------------------

namespace {

void check_stretch(const StretchOptions& options) {
  if (!(options.exaggeration >= 0.0) || !std::isfinite(options.exaggeration)) {
    throw std::invalid_argument("the stretch exaggeration must be a finite number >= 0");
  }
  if (!(options.max_stretch >= 1.0)) throw std::invalid_argument("the stretch clamp must be >= 1");
}

// The squash and stretch of a followed line: each segment's ratio to its rest length (its share
// s_{k+1} - s_k of rest_length) exaggerated and clamped as the options say.
PolarLine stretched(PolarLine line, const Eigen::VectorXd& s, double rest_length, const StretchOptions& options) {
  const bool plain = options.exaggeration == 1.0 && std::isinf(options.max_stretch);
  if (plain || !(rest_length > 0.0)) return line;
  const double clamp_lo = 1.0 / options.max_stretch, clamp_hi = options.max_stretch;
  for (Eigen::Index j = 0; j < line.segments(); ++j) {
    const double rest = (s(j + 1) - s(j)) * rest_length;
    const double ratio = line.length(j) / rest;
    line.length(j) = rest * std::clamp(std::pow(ratio, options.exaggeration), clamp_lo, clamp_hi);
  }
  return line;
}

}  // namespace

PathFollowingDloa::PathFollowingDloa(Polyline2 stroke_vp, double body_ratio, StretchOptions options)
    : path_(std::move(stroke_vp), body_ratio), options_(options) {
  check_stretch(options_);
  rest_length_ = path_.body_ratio() * path_.stroke().length();
}

PolarLine PathFollowingDloa::at(double t, const Eigen::VectorXd& s) const {
  check_parameters(s);
  Eigen::VectorXd w(s.size());
  for (Eigen::Index k = 0; k < s.size(); ++k) w(k) = PathFollowing::window(s(k), t, path_.body_ratio());
  return stretched(PolarLine::from_points(path_.stroke().at_increasing(w)), s, rest_length_, options_);
}

TrailingDloa::TrailingDloa(Polyline2 stroke_vp, double lead_ratio, double body_ratio, StretchOptions options)
    : stroke_(std::move(stroke_vp)), lead_(lead_ratio), b_(body_ratio), options_(options) {
  if (!(lead_ > 0.0 && lead_ < 1.0)) throw std::invalid_argument("the body ratio of the line continued must lie in (0, 1)");
  if (!(b_ > 0.0) || !std::isfinite(b_)) throw std::invalid_argument("a continuing line's body ratio must be > 0");
  check_stretch(options_);
  length_ = stroke_.length();
  rest_length_ = b_ * length_;
  const Points2& p = stroke_.points();
  start_ = p.row(0).transpose();
  // Backwards from the start: away from the first point at least 1% of the stroke's length on.
  back_ = Vec2(-1.0, 0.0);
  for (Eigen::Index j = 1; j < p.rows(); ++j) {
    const Vec2 d = start_ - Vec2(p.row(j).transpose());
    if (d.norm() >= 0.01 * length_ || j == p.rows() - 1) {
      if (d.norm() > 0.0) back_ = d.normalized();
      break;
    }
  }
}

PolarLine TrailingDloa::at(double t, const Eigen::VectorXd& s) const {
  check_parameters(s);
  Eigen::VectorXd w(s.size());
  for (Eigen::Index k = 0; k < s.size(); ++k) w(k) = window(s(k), t, lead_, b_);
  Points2 points = stroke_.at_increasing(w.cwiseMax(0.0));
  for (Eigen::Index k = 0; k < s.size() && w(k) < 0.0; ++k) {
    points.row(k) = (start_ + (-w(k)) * length_ * back_).transpose();  // on the extension
  }
  return stretched(PolarLine::from_points(points), s, rest_length_, options_);
}

// --- Lines carried by what they hang from ----------------------------------------------------------

CarriedDloa::CarriedDloa(DloaPtr relative, Points2 root_vp, Eigen::VectorXd phi)
    : relative_(std::move(relative)), root_vp_(std::move(root_vp)), phi_(std::move(phi)) {
  if (!relative_) throw std::invalid_argument("a carried line needs a line to carry");
  if (phi_.size() == 0 || root_vp_.rows() != phi_.size() || !root_vp_.allFinite() || !phi_.allFinite()) {
    throw std::invalid_argument("a carried line needs one finite root place and turn per frame");
  }
}

std::pair<Vec2, double> CarriedDloa::frame_at(double t) const {
  const Eigen::Index n = phi_.size();
  if (n == 1) return {Vec2(root_vp_.row(0).transpose()), phi_(0)};
  const double x = std::clamp(t, 0.0, 1.0) * static_cast<double>(n - 1);
  const Eigen::Index k = std::min<Eigen::Index>(static_cast<Eigen::Index>(std::floor(x)), n - 2);
  const double f = x - static_cast<double>(k);
  return {Vec2(((1.0 - f) * root_vp_.row(k) + f * root_vp_.row(k + 1)).transpose()),
          (1.0 - f) * phi_(k) + f * phi_(k + 1)};
}

PolarLine CarriedDloa::at(double t, const Eigen::VectorXd& s) const {
  PolarLine line = relative_->at(t, s);
  const auto [root, phi] = frame_at(t);
  const Eigen::Rotation2Dd turn(phi);
  line.root = turn * line.root + root;
  line.angle.array() += phi;
  line.direction.resize(0, 2);
  return line;
}

// --- Keyframed lines ----------------------------------------------------------------------------

KeyframedDloa::KeyframedDloa(std::vector<KeyLine> keys, double period) : keys_(std::move(keys)), period_(period) {
  if (keys_.empty()) throw std::invalid_argument("a keyframed line of action needs at least one key");
  for (size_t k = 0; k < keys_.size(); ++k) {
    const Points2& p = keys_[k].points_vp;
    if (p.rows() < 2 || !p.allFinite()) {
      std::ostringstream msg;
      msg << "key " << k << " needs at least 2 finite points, it has " << p.rows();
      throw std::invalid_argument(msg.str());
    }
    if (!std::isfinite(keys_[k].t) || (k > 0 && !(keys_[k].t > keys_[k - 1].t))) {
      throw std::invalid_argument("key times must be finite and strictly increasing");
    }
  }
  // Drawing directions: reverse a key whose start lies nearer the previous key's end.
  for (size_t k = 1; k < keys_.size(); ++k) {
    const Points2& prev = keys_[k - 1].points_vp;
    Points2& cur = keys_[k].points_vp;
    const auto first = [](const Points2& p) { return Vec2(p.row(0).transpose()); };
    const auto last = [](const Points2& p) { return Vec2(p.row(p.rows() - 1).transpose()); };
    const double same = (first(cur) - first(prev)).norm() + (last(cur) - last(prev)).norm();
    const double flipped = (first(cur) - last(prev)).norm() + (last(cur) - first(prev)).norm();
    if (flipped < same) cur = cur.colwise().reverse().eval();
  }
  if (!(period_ >= 0.0) || !std::isfinite(period_)) throw std::invalid_argument("a loop's period must be 0 or more");
  if (period_ > 0.0) {
    first_t_ = keys_.front().t;
    if (!(keys_.back().t - first_t_ < period_)) {
      throw std::invalid_argument("looping key lines must lie within one period from the first (their span is not "
                                  "shorter than the loop)");
    }
    // The loop's neighbours: the last key one period before the first, the first two one period
    // after the last, so the interpolation and its tangents run on across the seam.
    const std::vector<KeyLine> one = keys_;
    keys_.clear();
    keys_.push_back({one.back().t - period_, one.back().points_vp});
    keys_.insert(keys_.end(), one.begin(), one.end());
    keys_.push_back({one.front().t + period_, one.front().points_vp});
    if (one.size() > 1) keys_.push_back({one[1].t + period_, one[1].points_vp});
  }
}

std::shared_ptr<const KeyframedDloa::Resampled> KeyframedDloa::keys_at(const Eigen::VectorXd& s) const {
  {
    const std::lock_guard lock(cache_mutex_);
    if (cache_ && cache_->s.size() == s.size() && cache_->s == s) return cache_;
  }
  auto fresh = std::make_shared<Resampled>();
  fresh->s = s;
  for (const KeyLine& key : keys_) {
    PolarLine line = PolarLine::from_points(points_at_fractions(key.points_vp, s));
    if (!fresh->lines.empty()) line.unwrap_to(fresh->lines.back());
    fresh->lines.push_back(std::move(line));
  }
  const std::lock_guard lock(cache_mutex_);
  cache_ = fresh;
  return fresh;
}

PolarLine KeyframedDloa::at(double t, const Eigen::VectorXd& s) const {
  check_parameters(s);
  if (period_ > 0.0) {
    const double into = std::fmod(t - first_t_, period_);
    t = first_t_ + (into < 0.0 ? into + period_ : into);
  }
  const std::shared_ptr<const Resampled> resampled = keys_at(s);
  const std::vector<PolarLine>& k = resampled->lines;
  const size_t n = k.size();
  if (n == 1 || t <= keys_.front().t) return k.front();
  if (t >= keys_.back().t) return k.back();
  const size_t i = static_cast<size_t>(
      std::upper_bound(keys_.begin(), keys_.end(), t, [](double v, const KeyLine& key) { return v < key.t; }) -
      keys_.begin()) - 1;  // keys_[i].t <= t < keys_[i + 1].t
  const Eigen::Index m = s.size() - 1;
  const auto psi = [&](size_t j) {
    Eigen::VectorXd v(2 * m + 2);
    v << k[j].angle, k[j].length, k[j].root;
    return v;
  };
  const auto is_hold = [&](size_t a, size_t b) { return psi(a).isApprox(psi(b), 1e-12); };
  // Catmull-Rom tangents for non-uniform key times; one-sided at the ends; zero around holds.
  const auto tangent = [&](size_t j) -> Eigen::VectorXd {
    if ((j > 0 && is_hold(j - 1, j)) || (j + 1 < n && is_hold(j, j + 1))) return Eigen::VectorXd::Zero(2 * m + 2);
    const size_t lo = j > 0 ? j - 1 : j, hi = j + 1 < n ? j + 1 : j;
    return (psi(hi) - psi(lo)) / (keys_[hi].t - keys_[lo].t);
  };
  const double h = keys_[i + 1].t - keys_[i].t;
  const double x = (t - keys_[i].t) / h;
  const double x2 = x * x, x3 = x2 * x;
  const double h00 = 2 * x3 - 3 * x2 + 1, h10 = x3 - 2 * x2 + x, h01 = -2 * x3 + 3 * x2, h11 = x3 - x2;
  const Eigen::VectorXd v = h00 * psi(i) + h10 * h * tangent(i) + h01 * psi(i + 1) + h11 * h * tangent(i + 1);
  PolarLine out;
  out.angle = v.head(m);
  out.length = v.segment(m, m).cwiseMax(0.0);  // Hermite may overshoot below zero: no negative lengths
  out.root = v.tail<2>();
  return out;
}

// --- Blends and corrections ----------------------------------------------------------------------

double Influence::weight(double t) const {
  const double fall = peak + hold;
  if (t >= peak && t <= fall) return 1.0;
  if (t < peak) {
    if (t <= start) return 0.0;
    return std::isinf(start) ? 1.0 : smoothstep((t - start) / (peak - start));
  }
  if (t >= end) return 0.0;
  return std::isinf(end) ? 1.0 : smoothstep((end - t) / (end - fall));
}

BlendDloa::BlendDloa(DloaPtr base, DloaPtr overlay, Influence influence)
    : base_(std::move(base)), overlay_(std::move(overlay)), influence_(influence) {
  if (!base_ || !overlay_) throw std::invalid_argument("a blend needs two lines of action");
  if (!(influence_.start <= influence_.peak && influence_.hold >= 0.0 &&
        influence_.peak + influence_.hold <= influence_.end)) {
    throw std::invalid_argument("an interval of influence needs start <= peak <= peak + hold <= end");
  }
}

PolarLine BlendDloa::at(double t, const Eigen::VectorXd& s) const {
  const double w = influence_.weight(t);
  if (w <= 0.0) return base_->at(t, s);
  if (w >= 1.0) return overlay_->at(t, s);
  return blend(base_->at(t, s), overlay_->at(t, s), w);
}

RelativeKeyDloa::RelativeKeyDloa(DloaPtr base, Points2 key_vp, Points2 reference_vp, Eigen::VectorXd reference_s,
                                 Influence influence)
    : base_(std::move(base)), key_vp_(std::move(key_vp)), influence_(influence) {
  if (!base_) throw std::invalid_argument("a relative key needs a line of action underneath");
  if (key_vp_.rows() < 2 || !key_vp_.allFinite()) throw std::invalid_argument("a relative key needs at least 2 finite points");
  if (reference_vp.rows() < 2 || reference_s.size() != reference_vp.rows() || !reference_vp.allFinite()) {
    throw std::invalid_argument("a relative key's reference line needs at least 2 finite points, one parameter each");
  }
  check_parameters(reference_s);
  if (reference_s(0) != 0.0 || reference_s(reference_s.size() - 1) != 1.0) {
    throw std::invalid_argument("a relative key's reference line must run over the whole line (parameters 0 to 1)");
  }
  reference_ = Polyline2(std::move(reference_vp), std::move(reference_s));
  if (!(influence_.start <= influence_.peak && influence_.hold >= 0.0 &&
        influence_.peak + influence_.hold <= influence_.end)) {
    throw std::invalid_argument("an interval of influence needs start <= peak <= peak + hold <= end");
  }
}

std::shared_ptr<const RelativeKeyDloa::Offset> RelativeKeyDloa::offset_at(const Eigen::VectorXd& s) const {
  {
    const std::lock_guard lock(cache_mutex_);
    if (cache_ && cache_->s.size() == s.size() && cache_->s == s) return cache_;
  }
  auto fresh = std::make_shared<Offset>();
  fresh->s = s;
  const PolarLine reference = PolarLine::from_points(reference_.at_increasing(s));
  PolarLine key = PolarLine::from_points(points_at_fractions(key_vp_, s));
  key.unwrap_to(reference);
  const Eigen::Index m = key.segments();
  fresh->angle = key.angle - reference.angle;
  fresh->ratio = Eigen::VectorXd::Ones(m);
  fresh->added = Eigen::VectorXd::Zero(m);
  for (Eigen::Index j = 0; j < m; ++j) {
    if (reference.length(j) > 0.0) {
      fresh->ratio(j) = key.length(j) / reference.length(j);
    } else {
      fresh->added(j) = key.length(j);
    }
  }
  fresh->root = key.root - reference.root;
  const std::lock_guard lock(cache_mutex_);
  cache_ = fresh;
  return fresh;
}

PolarLine RelativeKeyDloa::at(double t, const Eigen::VectorXd& s) const {
  PolarLine line = base_->at(t, s);
  const double w = influence_.weight(t);
  if (w <= 0.0) return line;
  check_parameters(s);
  const std::shared_ptr<const Offset> offset = offset_at(s);
  line.angle += w * offset->angle;
  for (Eigen::Index j = 0; j < line.segments(); ++j) {
    line.length(j) = line.length(j) * (w >= 1.0 ? offset->ratio(j) : std::pow(offset->ratio(j), w)) + w * offset->added(j);
  }
  line.root += w * offset->root;
  line.direction.resize(0, 2);  // the angles changed: the cached directions no longer hold
  return line;
}

WaveDloa::WaveDloa(DloaPtr base, const Points2& wave_vp, double window, Options options)
    : base_(std::move(base)), wave_(wave_vp), window_(window), options_(options) {
  if (!base_) throw std::invalid_argument("a wave needs a line of action underneath");
  if (wave_.rows() < 2 || !wave_.allFinite()) throw std::invalid_argument("a wave needs at least 2 finite points");
  if (!(window_ > 0.0 && window_ <= 1.0 + 1e-9)) {
    throw std::invalid_argument("the body is longer than the wave stroke: draw the wave at least as long as the body");
  }
  if (!std::isfinite(options_.cycles) || !std::isfinite(options_.amplitude)) {
    throw std::invalid_argument("a wave's cycles and amplitude must be finite");
  }
  const Eigen::Index n = wave_.rows();
  arc_.resize(n);
  arc_(0) = 0.0;
  for (Eigen::Index j = 1; j < n; ++j) arc_(j) = arc_(j - 1) + (wave_.row(j) - wave_.row(j - 1)).norm();
  if (!(arc_(n - 1) > 0.0)) throw std::invalid_argument("a wave stroke needs a length");
  arc_ /= arc_(n - 1);
  reference_ = (wave_.row(n - 1) - wave_.row(0)).transpose();
  if (!(reference_.norm() > 0.0)) {
    throw std::invalid_argument("a wave stroke must not end where it starts (its reference axis has no direction)");
  }
}

Vec2 WaveDloa::extended(double u) const {
  const double turns = std::floor(u);
  const double f = u - turns;
  const Eigen::Index n = wave_.rows();
  // (arc_ is increasing from 0 to 1: the segment holding f)
  const auto* begin = arc_.data();
  Eigen::Index j = std::upper_bound(begin, begin + n, f) - begin;
  j = std::clamp<Eigen::Index>(j, 1, n - 1);
  const double seg = arc_(j) - arc_(j - 1);
  const double a = seg > 0.0 ? std::clamp((f - arc_(j - 1)) / seg, 0.0, 1.0) : 1.0;
  const Vec2 point = ((1.0 - a) * wave_.row(j - 1) + a * wave_.row(j)).transpose();
  return point + turns * reference_;
}

Eigen::VectorXd WaveDloa::offsets(double t, const Eigen::VectorXd& s) const {
  check_parameters(s);
  const double phase = options_.cycles * t;
  const double sign = options_.travel == Travel::kHeadToTail ? -1.0 : 1.0;
  const Vec2 x = reference_.normalized();
  Eigen::VectorXd out(s.size() - 1);
  Vec2 previous = extended(window_ * s(0) + sign * phase);
  for (Eigen::Index k = 0; k + 1 < s.size(); ++k) {
    const Vec2 next = extended(window_ * s(k + 1) + sign * phase);
    const Vec2 chord = next - previous;
    out(k) = std::atan2(x.x() * chord.y() - x.y() * chord.x(), x.dot(chord));
    previous = next;
  }
  return out;
}

PolarLine WaveDloa::at(double t, const Eigen::VectorXd& s) const {
  PolarLine line = base_->at(t, s);
  const double w = options_.amplitude * options_.influence.weight(t);
  if (w == 0.0) return line;
  line.angle += w * offsets(t, s);
  line.direction.resize(0, 2);  // the angles changed: the cached directions no longer hold
  return line;
}

TrajectoryCorrection::TrajectoryCorrection(DloaPtr base, std::function<Vec2(double)> trajectory, Influence influence)
    : base_(std::move(base)), trajectory_(std::move(trajectory)), influence_(influence) {
  if (!base_ || !trajectory_) throw std::invalid_argument("a trajectory correction needs a line and a trajectory");
}

PolarLine TrajectoryCorrection::at(double t, const Eigen::VectorXd& s) const {
  PolarLine line = base_->at(t, s);
  const double w = influence_.weight(t);
  if (w > 0.0) line.root += w * (trajectory_(t) - line.centre_of_mass());
  return line;
}

}  // namespace sts
