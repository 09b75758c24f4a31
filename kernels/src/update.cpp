// The NDOB's per-sample backward- or forward-Euler update in one C++ call: nldob/observers/base.py's
// update -> _update_one -> _take (checks, sample 0, the step, the overflow check, _remember, _output) with
// the compiled branch of ndob_steps.BackwardEuler.step or ForwardEuler.step, for the observers on which
// nothing else runs.
//
// One state, the Python observer's. A call reads the observer's, its kernel's and its robot's attributes
// (from their instance dictionaries: _state, _initial, _previous, _pending, _dt, limit; carry,
// last_effort, gain, dt, current, root, armature; _viscous, _coulomb, _friction_kind) and, when it takes
// the sample, replaces them by new arrays as the Python path does (steps replace those arrays, never write
// into them: base.Observer._history). So update, update_block, apply, estimate, reset and the setters of
// dt and gain interleave in any order, and an estimate is the Python backend's to the last bit: the same
// ABA (libpinocchio_default's, on the kernel's folded or unfolded pin.Model and its pin.Data) and the
// elementwise operations in numpy's order (-ffp-contract=off).
//
// A call *declines* (returns None, changes nothing) whenever the Python path has anything else to do,
// and nldob then runs that path, whose checks raise the library's errors with its messages:
//   - an update pending apply(tau) (InvalidParameterError);
//   - an input that is not an exact numpy.ndarray of native float64, aligned, C-contiguous, of shape (nq,)
//     or (nv,), or not finite (lists, other dtypes, joint angles, NaN: the Python checks convert or raise);
//   - a dt that is not a Python float, or not finite and > 0;
//   - a step whose estimate is not finite (huge finite inputs overflowing: NonFiniteError, naming them);
//   - a forward-Euler step not certainly within its stability bound (below);
//   - an attribute of an unexpected kind (an observer changed by hand).
// Robots with unit blocks (quaternions, (cos, sin) pairs: RobotModel.normalized and pin.interpolate
// midpoints), derived velocities and the other discretizations get no stepper at all (nonlinear.py).
//
// Step k of backward Euler (ndob_steps.BackwardEuler), q~ = (q_{k-1} + q_k) / 2, v~ = (v_{k-1} + v_k) / 2:
//   E_k = tau_{k-1} - F(v~),  F(v) = b v + f_c sgn(v)  (sgn(0) = 0; only the terms with non-zero coefficients),
//   W_k = c (v_k - v_{k-1}),
//   u = x_{k-1} + ((E_k - E_{k-1}) + W_k)  (after a reset: u = (E_k + d_{k-1}) + W_k),
//   x_k = u - S(u),  d_k = x_k - E_k,
// S(u) = ABA of the model folded for alpha = c dt at (q~, sqrt(alpha) v~, u) for the default step, else
// alpha_k times the ABA of the unfolded copy with armature a + alpha_k at (q~, v~, u), alpha_k = c dt_k.
// Step k of forward Euler (ndob_steps.ForwardEuler), every term at sample k-1:
//   E_k = tau_{k-1} - F(v_{k-1}),  u = E_k + d_{k-1},  d_k = ((u - S0(u)) - E_k) + W_k,
// S0(u) = ABA of the model folded with shift 0 at (q_{k-1}, sqrt(alpha) v_{k-1}, u), or alpha_k times the plain
// model's ABA at (q_{k-1}, v_{k-1}, u). Its stability check (ForwardEuler.check: raise or warn when
// alpha / lambda_min(D(q_{k-1})) >= 2, lambda_min by LAPACK's eigvalsh) stays Python's: here a Cholesky of
// D - (alpha/2 + delta) I, delta = 64 (nv + 1) eps tr(D), only proves the step stable. A successful Cholesky
// of A in floating point is the exact one of A + dA with |dA|_2 <= (nv + 1) eps tr(A) (Higham, Thm 10.3),
// so lambda_min(D) > alpha/2 + delta - (nv + 1) eps tr(D), and eigvalsh's lambda_min is within a few
// nv eps |D|_2 <= nv eps tr(D) of it: Python's ratio is below 2 too, and its check would do nothing. If the
// Cholesky fails (the step near or past its bound) the call declines and Python decides, with its numbers.
// The arrays handed back (the estimate and what the observer keeps) are the only allocations; the
// temporaries are the object's.
#include "common.hpp"

#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/crba.hpp>

#include <Eigen/Cholesky>

#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <numpy/arrayobject.h>

#include <algorithm>
#include <cmath>
#include <limits>

namespace nldob_kernels
{
  namespace
  {
    // RobotModel's friction kinds (nldob/model.py: _NONE, _VISCOUS, _COULOMB, _BOTH).
    constexpr long VISCOUS = 1, COULOMB = 2;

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

    // np.sign: -1, 0 or 1 (0 for -0.0 too).
    double sign(double x)
    {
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
  } // namespace

  class NdobStepper
  {
  public:
    NdobStepper(
      nb::handle kernel, nb::handle robot, nb::handle unfolded, nb::handle unfolded_data, double same_step, bool forward)
    : forward_(forward)
    , kernel_(dict_of(kernel))
    , robot_(dict_of(robot))
    , kernel_object_(nb::borrow(kernel))
    , unfolded_(extract<Model>(unfolded, "Model"))
    , unfolded_data_(extract<Data>(unfolded_data, "Data"))
    , unfolded_objects_(nb::make_tuple(unfolded, unfolded_data))
    , nq_(unfolded_.nq)
    , nv_(unfolded_.nv)
    , same_step_(same_step)
    , q_mid_(nq_)
    , v_mid_(nv_)
    , w_(nv_)
    , u_(nv_)
    , zeros_(Vector::Zero(nv_))
    , shifted_(nv_, nv_)
    , cholesky_(static_cast<Eigen::Index>(nv_))
    {
      if (nq_ != nv_)
        throw nb::value_error("NdobStepper: the robot has unit blocks (nq != nv): the Python path updates it");
    }

    // The estimate at this sample (a new array, clipped to limit), or None: declined, nothing changed.
    nb::object update(nb::handle observer, nb::handle q, nb::handle v, nb::handle tau, nb::handle dt)
    {
      const nb::object obs = dict_of(observer);
      if (item(obs, keys_.pending) != Py_False)
        return nb::none();
      const bool no_torque = tau.is_none();
      const double * q1 = numbers(q.ptr(), nq_, true);
      const double * v1 = numbers(v.ptr(), nv_, true);
      const double * tau1 = no_torque ? zeros_.data() : numbers(tau.ptr(), nv_, true);
      if (q1 == nullptr || v1 == nullptr || tau1 == nullptr || !finite(q1, nq_) || !finite(v1, nv_) || !finite(tau1, nv_))
        return nb::none();
      // samples.nominal: a step within same_step (relative) of the default is the default
      const double nominal = float_of(item(obs, keys_.dt_));
      double step = nominal;
      if (!dt.is_none())
      {
        step = float_of(dt.ptr());
        if (!(std::isfinite(step) && step > 0.0))
          return nb::none();
        if (std::fabs(step - nominal) <= same_step_ * nominal)
          step = nominal;
      }
      if (!(std::isfinite(nominal) && nominal > 0.0))
        return nb::none();
      PyObject * limit_object = item(obs, keys_.limit);
      const double * limit = limit_object == Py_None ? nullptr : numbers(limit_object, nv_, false);
      if (limit_object == nullptr || (limit_object != Py_None && limit == nullptr))
        return nb::none();
      PyObject * previous = item(obs, keys_.previous);
      if (previous == nullptr)
        return nb::none();

      nb::object state;
      nb::object carry, effort;  // null: sample 0 (the kernel's carry becomes None)
      if (previous == Py_None)
      {
        // sample 0: the initial estimate, the kernel forgets its carry (_take, BackwardEuler.start)
        const double * initial = numbers(item(obs, keys_.initial), nv_, false);
        if (initial == nullptr)
          return nb::none();
        state = Fresh(nv_, initial).object;
      }
      else
      {
        if (!PyTuple_CheckExact(previous) || PyTuple_GET_SIZE(previous) != 3)
          return nb::none();
        const double * q0 = numbers(PyTuple_GET_ITEM(previous, 0), nq_, false);
        const double * v0 = numbers(PyTuple_GET_ITEM(previous, 1), nv_, false);
        const double * tau0 = numbers(PyTuple_GET_ITEM(previous, 2), nv_, false);
        const double * d0 = numbers(item(obs, keys_.state), nv_, false);
        if (q0 == nullptr || v0 == nullptr || tau0 == nullptr || d0 == nullptr)
          return nb::none();
        Fresh d(nv_);
        if (forward_)
        {
          if (!forward_step(q0, v0, v1, tau0, d0, step, d.data))
            return nb::none();
        }
        else
        {
          Fresh x(nv_), e(nv_);
          if (!backward_step(q0, q1, v0, v1, tau0, d0, step, x.data, e.data))
            return nb::none();
          for (std::size_t j = 0; j < nv_; ++j)
            d.data[j] = x.data[j] - e.data[j];
          carry = std::move(x.object);
          effort = std::move(e.object);
        }
        if (!finite(d.data, nv_))  // an overflow: the Python path raises NonFiniteError naming the inputs
          return nb::none();
        state = std::move(d.object);
      }

      // commit: what _take leaves (the kernel's carry and effort, the state, _remember's copies)
      Fresh out(nv_);
      const double * s = static_cast<const double *>(PyArray_DATA(reinterpret_cast<PyArrayObject *>(state.ptr())));
      for (std::size_t j = 0; j < nv_; ++j)
      {
        double y = s[j];
        if (limit != nullptr)  // np.clip(state, -limit, limit): max with the lower bound, then min with the upper
        {
          const double lower = -limit[j];
          y = y < lower ? lower : y;
          y = y > limit[j] ? limit[j] : y;
        }
        out.data[j] = y;
      }
      nb::object remembered =
        nb::make_tuple(Fresh(nq_, q1).object, Fresh(nv_, v1).object, Fresh(nv_, tau1).object);
      if (previous == Py_None)  // the kernel's start(): backward Euler forgets its carry, forward Euler warns again
        set(kernel_, forward_ ? keys_.warned : keys_.carry, forward_ ? Py_False : Py_None);
      else if (!forward_)
      {
        set(kernel_, keys_.carry, carry.ptr());
        set(kernel_, keys_.last_effort, effort.ptr());
      }
      set(obs, keys_.state, state.ptr());
      set(obs, keys_.previous, remembered.ptr());
      if (no_torque)  // update(q, v) without tau: apply(tau) must come before the next update
        set(obs, keys_.pending, Py_True);
      return std::move(out.object);
    }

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

  private:
    // E = tau - F(v) into e, with RobotModel.friction_unchecked's terms (those whose coefficients are not all
    // zero); false: declined (an attribute of an unexpected kind).
    bool effort_into(const double * tau, const double * v, double * e)
    {
      PyObject * kind_object = item(robot_, keys_.friction_kind);
      if (kind_object == nullptr || !PyLong_CheckExact(kind_object))
        return false;
      const long kind = PyLong_AsLong(kind_object);
      const double * viscous = numbers(item(robot_, keys_.viscous), nv_, false);
      const double * coulomb = numbers(item(robot_, keys_.coulomb), nv_, false);
      if (((kind & VISCOUS) && viscous == nullptr) || ((kind & COULOMB) && coulomb == nullptr))
        return false;
      for (std::size_t j = 0; j < nv_; ++j)
      {
        if (kind == VISCOUS)
          e[j] = tau[j] - viscous[j] * v[j];
        else if (kind == COULOMB)
          e[j] = tau[j] - coulomb[j] * sign(v[j]);
        else if (kind == (VISCOUS | COULOMB))
          e[j] = tau[j] - (viscous[j] * v[j] + coulomb[j] * sign(v[j]));
        else
          e[j] = tau[j];
      }
      return true;
    }

    // The kernel's gain and default step; false: not floats.
    bool gain_and_step(double & gain, double & kernel_dt)
    {
      gain = float_of(item(kernel_, keys_.gain));
      kernel_dt = float_of(item(kernel_, keys_.dt));
      return std::isfinite(gain) && std::isfinite(kernel_dt);
    }

    // The backward-Euler step into x (x_k) and e (E_k); false: declined (an attribute of an unexpected kind).
    bool backward_step(
      const double * q0,
      const double * q1,
      const double * v0,
      const double * v1,
      const double * tau0,
      const double * d0,
      double step,
      double * x,
      double * e)
    {
      double gain, kernel_dt;
      PyObject * carry_object = item(kernel_, keys_.carry);
      if (!gain_and_step(gain, kernel_dt) || carry_object == nullptr)
        return false;
      const double * carry = carry_object == Py_None ? nullptr : numbers(carry_object, nv_, false);
      const double * last = numbers(item(kernel_, keys_.last_effort), nv_, false);
      if ((carry_object != Py_None && carry == nullptr) || (carry != nullptr && last == nullptr))
        return false;
      for (std::size_t j = 0; j < nq_; ++j)
        q_mid_[j] = 0.5 * (q0[j] + q1[j]);  // RobotModel.midpoint (a vector space)
      for (std::size_t j = 0; j < nv_; ++j)
        v_mid_[j] = 0.5 * (v0[j] + v1[j]);
      if (!effort_into(tau0, v_mid_.data(), e))
        return false;
      for (std::size_t j = 0; j < nv_; ++j)  // u = x + r: r = W after a reset, (E - E_{k-1}) + W after
      {
        const double w = gain * (v1[j] - v0[j]);
        u_[j] = carry == nullptr ? (e[j] + d0[j]) + w : carry[j] + ((e[j] - last[j]) + w);
      }
      if (step == kernel_dt)
      {
        Model * model = nullptr;
        Data * data = nullptr;
        if (!folded(v_mid_.data(), w_, model, data))
          return false;
        const Vector & solved = pinocchio::aba(*model, *data, ConstRef(q_mid_), ConstRef(w_), ConstRef(u_));
        for (std::size_t j = 0; j < nv_; ++j)
          x[j] = u_[j] - solved[j];
      }
      else
      {
        const double * armature = numbers(item(kernel_, keys_.armature), nv_, false);
        if (armature == nullptr)
          return false;
        const double alpha = gain * step;
        for (std::size_t j = 0; j < nv_; ++j)
          unfolded_.armature[j] = armature[j] + alpha;
        const Vector & solved = pinocchio::aba(unfolded_, unfolded_data_, ConstRef(q_mid_), ConstRef(v_mid_), ConstRef(u_));
        for (std::size_t j = 0; j < nv_; ++j)
          x[j] = u_[j] - alpha * solved[j];
      }
      return true;
    }

    // The forward-Euler step into d (d_k), if certainly stable; false: declined.
    bool forward_step(
      const double * q0, const double * v0, const double * v1, const double * tau0, const double * d0, double step,
      double * d)
    {
      double gain, kernel_dt;
      if (!gain_and_step(gain, kernel_dt))
        return false;
      const double alpha = gain * step;  // ForwardEuler.check's gain * dt
      const ConstRef q(ConstMap(q0, nq_)), v(ConstMap(v0, nv_));
      const Eigen::MatrixXd & M = pinocchio::crba(unfolded_, unfolded_data_, q);  // the upper triangle
      const double eps = std::numeric_limits<double>::epsilon();
      const double trace = M.diagonal().sum();
      const double shift = 0.5 * alpha + 64.0 * static_cast<double>(nv_ + 1) * eps * trace;
      shifted_.triangularView<Eigen::Upper>() = M.triangularView<Eigen::Upper>();
      shifted_.diagonal().array() -= shift;
      cholesky_.compute(shifted_);
      if (!std::isfinite(trace) || cholesky_.info() != Eigen::Success)
        return false;  // near or past the bound: ForwardEuler.check decides (raises, warns or passes)
      double * e = w_.data();  // E_k (w_ is free: the folded step's velocity goes into v_mid_)
      if (!effort_into(tau0, v0, e))
        return false;
      for (std::size_t j = 0; j < nv_; ++j)
        u_[j] = e[j] + d0[j];
      const Vector * solved = nullptr;
      if (step == kernel_dt)
      {
        Model * model = nullptr;
        Data * data = nullptr;
        if (!folded(v0, v_mid_, model, data))
          return false;
        solved = &pinocchio::aba(*model, *data, q, ConstRef(v_mid_), ConstRef(u_));
        for (std::size_t j = 0; j < nv_; ++j)
          d[j] = ((u_[j] - (*solved)[j]) - e[j]) + gain * (v1[j] - v0[j]);
      }
      else
      {
        solved = &pinocchio::aba(unfolded_, unfolded_data_, q, v, ConstRef(u_));
        for (std::size_t j = 0; j < nv_; ++j)
          d[j] = ((u_[j] - alpha * (*solved)[j]) - e[j]) + gain * (v1[j] - v0[j]);
      }
      return true;
    }

    // The kernel's folded model and data for the current alpha (kernel.current; made by kernel.folded()), and
    // the velocity it takes, sqrt(alpha) v (kernel.root * v), into w; false: declined.
    bool folded(const double * v, Vector & w, Model *& model, Data *& data)
    {
      PyObject * current = item(kernel_, keys_.current);
      if (current == Py_None)
      {
        kernel_object_.attr("folded")();
        current = item(kernel_, keys_.current);
      }
      if (current == nullptr || !PyTuple_CheckExact(current) || PyTuple_GET_SIZE(current) != 2)
        return false;
      if (current != current_.ptr())
      {
        folded_ = &extract<Model>(PyTuple_GET_ITEM(current, 0), "Model");
        folded_data_ = &extract<Data>(PyTuple_GET_ITEM(current, 1), "Data");
        current_ = nb::borrow(current);  // held: its models stay alive, its address is not reused
      }
      const double * root = numbers(item(kernel_, keys_.root), nv_, false);  // after folded(), which sets it
      if (root == nullptr)
        return false;
      model = folded_;
      data = folded_data_;
      for (std::size_t j = 0; j < nv_; ++j)
        w[j] = root[j] * v[j];
      return true;
    }

    struct Keys
    {
      nb::object pending = interned("_pending"), dt_ = interned("_dt"), limit = interned("limit"),
                 previous = interned("_previous"), initial = interned("_initial"), state = interned("_state"),
                 carry = interned("carry"), last_effort = interned("last_effort"), gain = interned("gain"),
                 dt = interned("dt"), current = interned("current"), root = interned("root"),
                 armature = interned("armature"), friction_kind = interned("_friction_kind"),
                 viscous = interned("_viscous"), coulomb = interned("_coulomb"), warned = interned("warned");
    } keys_;
    bool forward_;  // ForwardEuler's step (unfolded_: the plain model), else BackwardEuler's
    nb::object kernel_, robot_, kernel_object_;
    Model & unfolded_;
    Data & unfolded_data_;
    nb::object unfolded_objects_;  // keeps the unfolded model and data alive
    nb::object current_;
    Model * folded_ = nullptr;
    Data * folded_data_ = nullptr;
    std::size_t nq_, nv_;
    double same_step_;
    Vector q_mid_, v_mid_, w_, u_, zeros_;
    Eigen::MatrixXd shifted_;  // D - (alpha/2 + delta) I, its upper triangle
    Eigen::LLT<Eigen::MatrixXd, Eigen::Upper> cholesky_;
  };

  void add_update(nb::module_ & m)
  {
    if (_import_array() < 0)
      throw nb::python_error();
    nb::class_<NdobStepper>(
      m, "NdobStepper",
      "The NDOB's per-sample backward- or forward-Euler update in one call, on the observer's own state (update.cpp).")
      .def(
        nb::init<nb::handle, nb::handle, nb::handle, nb::handle, double, bool>(), nb::arg("kernel"), nb::arg("robot"),
        nb::arg("unfolded"), nb::arg("unfolded_data"), nb::arg("same_step"), nb::arg("forward"),
        "For an observer's BackwardEuler kernel (forward=False; its unfolded model and data) or ForwardEuler "
        "kernel (forward=True; its plain model and data), its robot (no unit blocks) and samples.SAME_STEP.")
      .def(
        "update", &NdobStepper::update, nb::arg("observer"), nb::arg("q").none(), nb::arg("v").none(), nb::arg("tau").none(),
        nb::arg("dt").none(),
        "The estimate of Observer.update(q, v, tau, dt), or None: declined (nothing changed; run the Python path).")
      .def(
        "apply", &NdobStepper::apply, nb::arg("observer"), nb::arg("tau").none(),
        "Observer.apply(tau) for a clean tau after a sample: True; else False (nothing changed).");
  }
} // namespace nldob_kernels
