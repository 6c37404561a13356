// The key fit's Python face (key_fit.hpp): sparse Bézier keys fitted to dense (F, C) channels with
// the plain channel-space error, and the keys' curves evaluated at every frame.
#include "spacetime_sketch/key_fit.hpp"

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <algorithm>
#include <stdexcept>
#include <string>
#include <vector>

namespace py = pybind11;

namespace {

using Array = py::array_t<double, py::array::c_style | py::array::forcecast>;
using ChannelsMap = Eigen::Map<const sts::Channels>;

ChannelsMap channels_of(const Array& a, const char* what) {
  if (a.ndim() != 2) throw std::invalid_argument(std::string(what) + " must be a 2D array (frames by channels)");
  return ChannelsMap(a.data(), a.shape(0), a.shape(1));
}

py::array_t<double> array_of(const sts::Channels& m) {
  py::array_t<double> out({m.rows(), m.cols()});
  std::copy(m.data(), m.data() + m.size(), out.mutable_data());
  return out;
}

py::array_t<double> array_of(const Eigen::VectorXd& v) {
  py::array_t<double> out(v.size());
  std::copy(v.data(), v.data() + v.size(), out.mutable_data());
  return out;
}

py::dict keys_dict(const sts::BezierKeys& keys) {
  const sts::BezierHandles hd = sts::handles(keys);
  py::dict out;
  out["frames"] = py::array_t<int>(static_cast<py::ssize_t>(keys.frames.size()), keys.frames.data());
  out["values"] = array_of(keys.value);
  out["slopes"] = array_of(keys.slope);
  out["left_frame"] = array_of(hd.left_frame);
  out["left_value"] = array_of(hd.left_value);
  out["right_frame"] = array_of(hd.right_frame);
  out["right_value"] = array_of(hd.right_value);
  return out;
}

py::dict fit_sparse_keys(const Array& dense, double tolerance, const std::vector<int>& forced_frames) {
  const ChannelsMap d = channels_of(dense, "dense");
  sts::KeyFitOptions options;
  options.forced_frames = forced_frames;
  sts::KeyFitResult r;
  {
    py::gil_scoped_release release;
    r = sts::fit_keys(d, sts::channel_max_abs_error(d), tolerance, options);
  }
  py::dict out = keys_dict(r.keys);
  out["error"] = array_of(r.error);
  out["max_error"] = r.max_error;
  return out;
}

py::array_t<double> evaluate_keys(const std::vector<int>& frames, const Array& values, const Array& slopes,
                                  int frame_count) {
  sts::BezierKeys keys;
  keys.frames = frames;
  keys.value = channels_of(values, "values");
  keys.slope = channels_of(slopes, "slopes");
  return array_of(sts::evaluate_hermite(keys, frame_count));
}

}  // namespace

void bind_key_fit(py::module_& m) {
  m.def("fit_sparse_keys", &fit_sparse_keys, py::arg("dense"), py::arg("tolerance"),
        py::arg("forced_frames") = std::vector<int>{},
        R"(Sparse Bezier keys shared by every channel, within tolerance of the dense channels.

dense: (F, C) float64, one row per frame of the baked range; tolerance >= 0, in the channels' units
(the error is the largest |curve - dense| over the channels at each frame); forced_frames: frame
indices that must be keys. Returns a dict: frames (K,) int, strictly increasing from 0 to F - 1;
values, slopes (K, C) (slopes in units per frame); the handles to write as ALIGNED Bezier keys:
left_frame, right_frame (K,) frame indices (add the range's first frame) and left_value,
right_value (K, C); error (F,) and max_error of the fitted curves.
Raises ValueError with a one-line reason on bad input.)");
  m.def("evaluate_keys", &evaluate_keys, py::arg("frames"), py::arg("values"), py::arg("slopes"),
        py::arg("frame_count"),
        R"(The curves of keys (frames (K,), values and slopes (K, C)) at every frame index 0 .. frame_count - 1,
as Blender evaluates them with the handles fit_sparse_keys returns: (frame_count, C).)");
}
