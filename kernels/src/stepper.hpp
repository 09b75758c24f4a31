// What the compiled per-sample updates share (update.cpp's NdobStepper, momentum.cpp's MomentumStepper):
// nldob/observers/base.py's update -> _update_one -> _take for the observers on which nothing else runs,
// on the Python observer's own state.
//
// One state, the Python observer's. A call reads the observer's, its kernel's and its robot's attributes
// from their instance dictionaries and, when it takes the sample, replaces them by new arrays as the
// Python path does (steps replace those arrays, never write into them: base.Observer._history). So update,
// update_block, apply, estimate, reset and the setters interleave in any order.
//
// A call *declines* (returns None, changes nothing) whenever the Python path has anything else to do, and
// nldob then runs that path, whose checks raise the library's errors with its messages. Stepper::intake
// declines
//   - an update pending apply(tau) (InvalidParameterError);
//   - an input that is not an exact numpy.ndarray of native float64, aligned, C-contiguous, of shape (nq,)
//     or (nv,), or not finite (lists, other dtypes, joint angles, NaN: the Python checks convert or raise);
//   - a dt that is not a Python float, or not finite and > 0 (samples.nominal: a step within same_step,
//     relative, of the observer's _dt is _dt);
//   - an attribute of an unexpected kind (an observer changed by hand);
// and each stepper declines the steps whose Python path raises or warns (an overflow: NonFiniteError naming
// the inputs; a step past a stability bound). Stepper::commit leaves what _take leaves: the state, _remember's
// copies in _previous, _pending after update(q, v), and returns _output's copy of the state clipped to limit.
//
// Everything here is in an unnamed namespace: each translation unit that includes it has its own numpy API
// table (import_numpy, from its add_* function) and its own copy of these helpers.
#pragma once
#include "common.hpp"

#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <numpy/arrayobject.h>

#include <algorithm>
#include <cmath>
#include <utility>

namespace nldob_kernels
{
  namespace
  {
    // RobotModel's friction kinds (nldob/model.py: _NONE, _VISCOUS, _COULOMB, _BOTH).
    constexpr long VISCOUS = 1, COULOMB = 2;

    // This translation unit's numpy C API (from its add_* function).
    void import_numpy()
    {
      if (_import_array() < 0)
        throw nb::python_error();
    }

    nb::object interned(const char * name)
    {
      return nb::steal(PyUnicode_InternFromString(name));
    }

    // The instance dictionary of an object (a new reference).
    nb::object dict_of(nb::handle object)
    {
      PyObject * dict = PyObject_GenericGetDict(object.ptr(), nullptr);
      if (dict == nullptr)
        throw nb::python_error();
      return nb::steal(dict);
    }

    // dict[key] (borrowed), nullptr if missing.
    PyObject * item(const nb::object & dict, const nb::object & key)
    {
      PyObject * found = PyDict_GetItemWithError(dict.ptr(), key.ptr());
      if (found == nullptr && PyErr_Occurred())
        throw nb::python_error();
      return found;
    }

    void set(const nb::object & dict, const nb::object & key, PyObject * value)
    {
      if (PyDict_SetItem(dict.ptr(), key.ptr(), value) < 0)
        throw nb::python_error();
    }

    // The numbers of a native float64, aligned, C-contiguous 1-d array of `size` entries (of exactly
    // numpy.ndarray when `exact`), else nullptr.
    const double * numbers(PyObject * object, npy_intp size, bool exact)
    {
      if (object == nullptr || !(exact ? PyArray_CheckExact(object) : PyArray_Check(object)))
        return nullptr;
      PyArrayObject * array = reinterpret_cast<PyArrayObject *>(object);
      if (
        PyArray_TYPE(array) != NPY_DOUBLE || PyArray_NDIM(array) != 1 || PyArray_DIM(array, 0) != size
        || !PyArray_ISCARRAY_RO(array) || !PyArray_ISNOTSWAPPED(array))
        return nullptr;
      return static_cast<const double *>(PyArray_DATA(array));
    }

    bool finite(const double * x, std::size_t n)
    {
      for (std::size_t j = 0; j < n; ++j)
        if (!std::isfinite(x[j]))
          return false;
      return true;
    }

    // A Python float's value, or NaN for anything else.
    double float_of(PyObject * object)
    {
      return object != nullptr && PyFloat_CheckExact(object) ? PyFloat_AS_DOUBLE(object) : std::nan("");
    }

    // np.sign: -1, 0 or 1 (0 for -0.0 too), NaN for NaN.
    double sign(double x)
    {
      if (std::isnan(x))
        return x;
      return x > 0.0 ? 1.0 : (x < 0.0 ? -1.0 : 0.0);
    }

    // A new float64 array of n entries (a new reference) and its numbers.
    struct Fresh
    {
      nb::object object;
      double * data;

      explicit Fresh(npy_intp n)
      {
        PyObject * array = PyArray_SimpleNew(1, &n, NPY_DOUBLE);
        if (array == nullptr)
          throw nb::python_error();
        object = nb::steal(array);
        data = static_cast<double *>(PyArray_DATA(reinterpret_cast<PyArrayObject *>(array)));
      }

      Fresh(npy_intp n, const double * from)
      : Fresh(n)
      {
        std::copy(from, from + n, data);
      }
    };

    // The attribute names the steppers read and replace, interned once per stepper.
    struct Keys
    {
      // the observer's (base.Observer) and the robot's (RobotModel)
      nb::object pending = interned("_pending"), dt_ = interned("_dt"), limit = interned("limit"),
                 previous = interned("_previous"), initial = interned("_initial"), state = interned("_state"),
                 friction_kind = interned("_friction_kind"), viscous = interned("_viscous"),
                 coulomb = interned("_coulomb");
      // the NDOB's kernels (ndob_steps.BackwardEuler, ForwardEuler)
      nb::object carry = interned("carry"), last_effort = interned("last_effort"), gain = interned("gain"),
                 dt = interned("dt"), current = interned("current"), root = interned("root"),
                 armature = interned("armature"), warned = interned("warned");
      // the momentum observer's (momentum.MomentumObserver, residual.ResidualObserver)
      nb::object momentum = interned("_momentum"), balance = interned("_balance"), gain_ = interned("_gain"),
                 filter_dt = interned("_filter_dt"), filter = interned("_filter"), keep = interned("_keep"),
                 filter_for = interned("_filter_for");
    };

    // The checked inputs of one sample and what the observer holds of the sample before.
    struct Sample
    {
      nb::object obs;  // the observer's instance dictionary
      const double *q = nullptr, *v = nullptr, *tau = nullptr;  // tau: zeros for update(q, v)
      bool no_torque = false;
      double step = 0.0;  // the step from the sample before (nominal: the observer's _dt exactly)
      const double * limit = nullptr;  // nullptr: no limit
      PyObject * previous = nullptr;  // Py_None at sample 0, else the 3-tuple _remember kept
      const double * tau0 = nullptr;  // its torque

      // Entry i of previous as n numbers (nullptr if not so).
      const double * kept(Py_ssize_t i, npy_intp n) const
      {
        return numbers(PyTuple_GET_ITEM(previous, i), n, false);
      }
    };

    // The base of the steppers: intake (the checks and the decline rules above), commit and apply.
    class Stepper
    {
    public:
      // apply(tau) when tau is a clean (nv,) float64 array and a sample was taken: true; else false, nothing changed.
      bool apply(nb::handle observer, nb::handle tau)
      {
        const nb::object obs = dict_of(observer);
        const double * t = numbers(tau.ptr(), nv_, true);
        PyObject * previous = item(obs, keys_.previous);
        if (t == nullptr || !finite(t, nv_) || previous == nullptr || !PyTuple_CheckExact(previous) || PyTuple_GET_SIZE(previous) != 3)
          return false;
        nb::object replaced = nb::make_tuple(
          nb::borrow(PyTuple_GET_ITEM(previous, 0)), nb::borrow(PyTuple_GET_ITEM(previous, 1)), Fresh(nv_, t).object);
        set(obs, keys_.previous, replaced.ptr());
        set(obs, keys_.pending, Py_False);
        return true;
      }

    protected:
      Stepper(nb::handle robot, std::size_t nq, std::size_t nv, double same_step)
      : robot_(dict_of(robot))
      , nq_(nq)
      , nv_(nv)
      , same_step_(same_step)
      , zeros_(Vector::Zero(static_cast<Eigen::Index>(nv)))
      {
      }

      // The sample's checked inputs into s; false: declined (nothing read is kept, nothing changed).
      bool intake(nb::handle observer, nb::handle q, nb::handle v, nb::handle tau, nb::handle dt, Sample & s)
      {
        s.obs = dict_of(observer);
        if (item(s.obs, keys_.pending) != Py_False)
          return false;
        s.no_torque = tau.is_none();
        s.q = numbers(q.ptr(), nq_, true);
        s.v = numbers(v.ptr(), nv_, true);
        s.tau = s.no_torque ? zeros_.data() : numbers(tau.ptr(), nv_, true);
        if (s.q == nullptr || s.v == nullptr || s.tau == nullptr || !finite(s.q, nq_) || !finite(s.v, nv_) || !finite(s.tau, nv_))
          return false;
        // samples.nominal: a step within same_step (relative) of the default is the default
        const double nominal = float_of(item(s.obs, keys_.dt_));
        s.step = nominal;
        if (!dt.is_none())
        {
          s.step = float_of(dt.ptr());
          if (!(std::isfinite(s.step) && s.step > 0.0))
            return false;
          if (std::fabs(s.step - nominal) <= same_step_ * nominal)
            s.step = nominal;
        }
        if (!(std::isfinite(nominal) && nominal > 0.0))
          return false;
        PyObject * limit = item(s.obs, keys_.limit);
        s.limit = limit == Py_None ? nullptr : numbers(limit, nv_, false);
        if (limit == nullptr || (limit != Py_None && s.limit == nullptr))
          return false;
        s.previous = item(s.obs, keys_.previous);
        if (s.previous == nullptr)
          return false;
        if (s.previous != Py_None)
        {
          if (!PyTuple_CheckExact(s.previous) || PyTuple_GET_SIZE(s.previous) != 3)
            return false;
          s.tau0 = s.kept(2, nv_);
          if (s.tau0 == nullptr)
            return false;
        }
        return true;
      }

      // The initial estimate as a new array (sample 0's state), or an empty object: declined.
      nb::object initial(const Sample & s) const
      {
        const double * initial = numbers(item(s.obs, keys_.initial), nv_, false);
        return initial == nullptr ? nb::object() : Fresh(nv_, initial).object;
      }

      // The sample taken: replace(), the stepper's own replacements, then what _take leaves (the state, _previous =
      // (kept_q, kept_v, a copy of tau), _pending after update(q, v)); the output, state clipped to limit.
      template<typename Replace>
      nb::object commit(Sample & s, const nb::object & state, nb::object kept_q, nb::object kept_v, Replace replace)
      {
        Fresh out(nv_);  // the allocations first: nothing is replaced unless all succeed
        const double * x = static_cast<const double *>(PyArray_DATA(reinterpret_cast<PyArrayObject *>(state.ptr())));
        for (std::size_t j = 0; j < nv_; ++j)
        {
          double y = x[j];
          if (s.limit != nullptr)  // np.clip(state, -limit, limit): max with the lower bound, then min with the upper
          {
            const double lower = -s.limit[j];
            y = y < lower ? lower : y;
            y = y > s.limit[j] ? s.limit[j] : y;
          }
          out.data[j] = y;
        }
        nb::object remembered = nb::make_tuple(std::move(kept_q), std::move(kept_v), Fresh(nv_, s.tau).object);
        replace();
        set(s.obs, keys_.state, state.ptr());
        set(s.obs, keys_.previous, remembered.ptr());
        if (s.no_torque)  // update(q, v) without tau: apply(tau) must come before the next update
          set(s.obs, keys_.pending, Py_True);
        return std::move(out.object);
      }

      // F(v) = b v + f_c sgn(v) into f with RobotModel.friction_unchecked's terms (those whose coefficients are
      // not all zero, in its order); f = nullptr: no friction. false: declined (an attribute of an unexpected kind).
      bool friction(const double * v, double * work, const double *& f)
      {
        const double *viscous, *coulomb;
        if (!friction_terms(viscous, coulomb))
          return false;
        const long kind = (viscous != nullptr ? VISCOUS : 0) | (coulomb != nullptr ? COULOMB : 0);
        f = kind == 0 ? nullptr : work;
        for (std::size_t j = 0; j < nv_ && kind != 0; ++j)
        {
          if (kind == VISCOUS)
            work[j] = viscous[j] * v[j];
          else if (kind == COULOMB)
            work[j] = coulomb[j] * sign(v[j]);
          else
            work[j] = viscous[j] * v[j] + coulomb[j] * sign(v[j]);
        }
        return true;
      }

      // RobotModel.friction_terms: the viscous and Coulomb coefficients of the terms friction_unchecked forms
      // (nullptr for a term it leaves out). false: declined (an attribute of an unexpected kind).
      bool friction_terms(const double *& viscous, const double *& coulomb)
      {
        PyObject * kind_object = item(robot_, keys_.friction_kind);
        if (kind_object == nullptr || !PyLong_CheckExact(kind_object))
          return false;
        const long kind = PyLong_AsLong(kind_object);
        viscous = (kind & VISCOUS) ? numbers(item(robot_, keys_.viscous), nv_, false) : nullptr;
        coulomb = (kind & COULOMB) ? numbers(item(robot_, keys_.coulomb), nv_, false) : nullptr;
        return !(((kind & VISCOUS) && viscous == nullptr) || ((kind & COULOMB) && coulomb == nullptr));
      }

      Keys keys_;
      nb::object robot_;  // the robot's instance dictionary
      std::size_t nq_, nv_;
      double same_step_;
      Vector zeros_;  // tau of update(q, v) (Observer._no_torque)
    };

    // The two methods every stepper's Python class has, with their one documentation: its own update and
    // Stepper's apply.
    template<typename T>
    void define_stepper_methods(nb::class_<T> & cls)
    {
      cls.def(
           "update", &T::update, nb::arg("observer"), nb::arg("q").none(), nb::arg("v").none(), nb::arg("tau").none(),
           nb::arg("dt").none(),
           "The estimate of Observer.update(q, v, tau, dt), or None: declined (nothing changed; run the Python path).")
        .def(
          "apply", [](T & self, nb::handle observer, nb::handle tau) { return self.apply(observer, tau); },
          nb::arg("observer"), nb::arg("tau").none(),
          "Observer.apply(tau) for a clean tau after a sample: True; else False (nothing changed).");
    }
  } // namespace
} // namespace nldob_kernels
