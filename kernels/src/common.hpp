// What the translation units of nldob's compiled kernels share: the types, the pin.Model and pin.Data
// handed over through boost.python, and the shape checks of the arrays nldob passes.
//
// The pin.Model and pin.Data are nldob's own objects (boost.python holds them; extract gives the C++
// objects), so the model is the same numbers: friction, payload, locked joints, the folded inertias.
#pragma once
#include <pinocchio/multibody/data.hpp>
#include <pinocchio/multibody/model.hpp>

#include <boost/python.hpp>

#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/string.h>

#include <optional>
#include <stdexcept>
#include <string>

namespace nb = nanobind;

namespace nldob_kernels
{
  using Model = pinocchio::Model;
  using Data = pinocchio::Data;
  using Vector = Eigen::VectorXd;
  using ConstRef = Eigen::Ref<const Vector>;
  using Map = Eigen::Map<Vector>;
  using ConstMap = Eigen::Map<const Vector>;
  // C-contiguous float64 arrays of one or two dimensions (a step, or a row per step).
  using Array = nb::ndarray<double, nb::c_contig, nb::device::cpu>;
  using ConstArray = nb::ndarray<const double, nb::c_contig, nb::device::cpu>;

  // Each translation unit registers its functions on the module.
  void add_ndob(nb::module_ & m);

  template<typename T>
  T & extract(nb::handle object, const char * what)
  {
    boost::python::extract<T &> found(object.ptr());
    if (!found.check())
      throw nb::type_error((std::string(what) + " is not a pinocchio." + what + " of the pin this was built for").c_str());
    return found();
  }

  // Rows of an array that holds `rows` vectors of `width` numbers each (one vector: a 1-d array).
  template<typename A>
  const double * rows_of(const A & array, std::size_t rows, std::size_t width, const char * name)
  {
    const std::size_t expected_ndim = rows == 1 && array.ndim() == 1 ? 1 : 2;
    const bool ok = array.ndim() == expected_ndim
                    && (expected_ndim == 1 ? array.shape(0) == width
                                           : array.shape(0) == rows && array.shape(1) == width);
    if (!ok)
      throw nb::value_error(
        (std::string(name) + " must hold " + std::to_string(rows) + " rows of " + std::to_string(width)
         + " numbers")
          .c_str());
    return array.data();
  }

  // The model, its data and the sizes of a run of steps whose configurations are the rows of Q.
  struct Run
  {
    Model & model;
    Data & data;
    std::size_t nq, nv, steps;
    const double * q;

    Run(nb::handle model_object, nb::handle data_object, const ConstArray & Q)
    : model(extract<Model>(model_object, "Model"))
    , data(extract<Data>(data_object, "Data"))
    , nq(static_cast<std::size_t>(model.nq))
    , nv(static_cast<std::size_t>(model.nv))
    , steps(Q.ndim() == 1 ? 1 : Q.shape(0))
    , q(rows_of(Q, steps, nq, "Q"))
    {
    }

    // One vector of nv numbers per step.
    template<typename A>
    const double * rows(const A & array, const char * name) const
    {
      return rows_of(array, steps, nv, name);
    }
  };

  // exact.cpp: the NDOB's zero-order-hold step.
  void add_exact(nb::module_ & m);
  // update.cpp: NdobStepper, the NDOB's per-sample update.
  void add_update(nb::module_ & m);
  // momentum.cpp: the momentum observer's terms and steps.
  void add_momentum(nb::module_ & m);
  // kalman.cpp: the Kalman momentum observer's steps.
  void add_kalman(nb::module_ & m);
  // higher_order.cpp: the higher-order momentum observer's steps.
  void add_higher_order(nb::module_ & m);
  // sliding_mode.cpp: the super-twisting momentum observer's steps.
  void add_sliding_mode(nb::module_ & m);
} // namespace nldob_kernels
