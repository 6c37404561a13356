// Conversions between the Python side (dicts of numpy arrays and plain values) and the core's bake
// input and result. Arrays in and out are float64 numpy arrays; matrices are row-major 4x4 (numpy's
// layout of Blender's Matrix). Every error is a std::invalid_argument (ValueError in Python) with
// one line naming the field.
#pragma once

#include "spacetime_sketch/bake.hpp"

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <optional>
#include <vector>

namespace sts_py {

namespace py = pybind11;
using Array = py::array_t<double, py::array::c_style | py::array::forcecast>;

// A C-contiguous array of the given shape holding a copy of data.
py::array_t<double> array(const double* data, std::vector<py::ssize_t> shape);

// The bake's whole input from its three parts (see the module's `bake` docstring for the keys).
// Unknown keys are refused, so a misspelt setting is an error and not a silent default.
sts::BakeInput bake_input(const py::dict& rig, const py::dict& base, const py::sequence& layers, double default_span);

// The rig part alone (the bake's `rig` dict): for questions about the body line.
sts::Rig rig_input(const py::dict& rig);

// Fills out with a bake's result; r's per-frame matrices move into arrays (no copy).
void result_dict(py::dict& out, sts::BakeResult&& r, const sts::ChainRest& chain, py::ssize_t frames);

// Sparse keys added to a result dict as "sparse": key frame indices, and per channel group
// (rotation, scale, location) the values and the ALIGNED handles.
void add_sparse_keys(py::dict& out, sts::SparseBakeKeys&& keys, const sts::ChainRest& chain, double tolerance);

// Sparse keys for a bake (fit_bake_keys), with contacts, part boundaries and over-sketched keys as
// forced key frames. Needs no Python (runs without the GIL).
sts::SparseBakeKeys fit_sparse_keys(const sts::BakeResult& r, const sts::Rig& rig, double tolerance);

// A spent result whose per-frame matrices come from the buffer pool, sized for a bake of `frames`
// frames of this body line (see sts::Bake's storage).
sts::BakeResult pooled_storage(const sts::ChainRest& chain, Eigen::Index frames);

}  // namespace sts_py
