// The NDOB's per-sample backward- or forward-Euler update in one C++ call: nldob/observers/base.py's
// update -> _update_one -> _take (checks, sample 0, the step, the overflow check, _remember, _output) with
// the compiled branch of ndob_steps.BackwardEuler.step or ForwardEuler.step, for the observers on which
// nothing else runs.
//
// One state, the Python observer's, read and replaced as stepper.hpp says (Stepper: the input checks, the
// decline rules, the commit): here also the kernel's carry, last_effort, gain, dt, current, root and armature.
// An estimate is the Python backend's to the last bit: the same ABA (libpinocchio_default's, on the kernel's
// folded or unfolded pin.Model and its pin.Data) and the elementwise operations in numpy's order
// (-ffp-contract=off). Besides Stepper's, a call declines a step whose estimate is not finite (huge finite
// inputs overflowing: NonFiniteError, naming them) and a forward-Euler step not certainly within its
// stability bound (below).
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
// forward_unproven applies the same proof (provably_stable) to every row of a forward-Euler block run, so that
// ForwardEuler.check_rows computes eigenvalues only for the rows it leaves.
// The arrays handed back (the estimate and what the observer keeps) are the only allocations; the
// temporaries are the object's.
#include "stepper.hpp"

#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/crba.hpp>

#include <Eigen/Cholesky>

#include <limits>

namespace nldob_kernels
{
  namespace
  {
  // Whether the forward-Euler step with alpha = c dt at a configuration whose CRBA (its upper triangle) is M is
  // certainly stable, alpha / lambda_min(D) < 2 for LAPACK's eigvalsh too: a Cholesky of D - (alpha/2 + delta) I
  // with delta = 64 (nv + 1) eps tr(D) succeeds (above). shifted, cholesky: the caller's work space.
  bool provably_stable(
    const Eigen::MatrixXd & M, double alpha, Eigen::MatrixXd & shifted, Eigen::LLT<Eigen::MatrixXd, Eigen::Upper> & cholesky)
  {
    const double eps = std::numeric_limits<double>::epsilon();
    const double trace = M.diagonal().sum();
    const double shift = 0.5 * alpha + 64.0 * static_cast<double>(M.rows() + 1) * eps * trace;
    shifted.triangularView<Eigen::Upper>() = M.triangularView<Eigen::Upper>();
    shifted.diagonal().array() -= shift;
    cholesky.compute(shifted);
    return std::isfinite(trace) && std::isfinite(alpha) && cholesky.info() == Eigen::Success;
  }

  // The rows k of a forward-Euler block (configurations Q[k], alpha[k] = c dt_k) that provably_stable cannot prove
  // stable, in order: ForwardEuler.check_rows hands them to LAPACK's eigvalsh, which decides (raises, warns or
  // passes). The model is the kernel's plain one, data its pin.Data (the CRBA's).
  nb::list forward_unproven(nb::handle model_object, nb::handle data_object, ConstArray Q, ConstArray alpha)
  {
    Run run(model_object, data_object, Q);
    const double * a = rows_of(alpha, 1, run.steps, "alpha");
    const Eigen::Index n = static_cast<Eigen::Index>(run.nv);
    Eigen::MatrixXd shifted(n, n);
    Eigen::LLT<Eigen::MatrixXd, Eigen::Upper> cholesky(n);
    nb::list unproven;
    const double * q = run.q;
    for (std::size_t k = 0; k < run.steps; ++k, q += run.nq)
    {
      const Eigen::MatrixXd & M = pinocchio::crba(run.model, run.data, ConstRef(ConstMap(q, run.nq)));
      if (!provably_stable(M, a[k], shifted, cholesky))
        unproven.append(k);
    }
    return unproven;
  }

  class NdobStepper : public Stepper
  {
  public:
    NdobStepper(
      nb::handle kernel, nb::handle robot, nb::handle unfolded, nb::handle unfolded_data, double same_step, bool forward)
    : Stepper(robot, static_cast<std::size_t>(extract<Model>(unfolded, "Model").nq),
              static_cast<std::size_t>(extract<Model>(unfolded, "Model").nv), same_step)
    , forward_(forward)
    , kernel_(dict_of(kernel))
    , kernel_object_(nb::borrow(kernel))
    , unfolded_(extract<Model>(unfolded, "Model"))
    , unfolded_data_(extract<Data>(unfolded_data, "Data"))
    , unfolded_objects_(nb::make_tuple(unfolded, unfolded_data))
    , q_mid_(nq_)
    , v_mid_(nv_)
    , w_(nv_)
    , u_(nv_)
    , f_(nv_)
    , shifted_(nv_, nv_)
    , cholesky_(static_cast<Eigen::Index>(nv_))
    {
      if (nq_ != nv_)
        throw nb::value_error("NdobStepper: the robot has unit blocks (nq != nv): the Python path updates it");
    }

    // The estimate at this sample (a new array, clipped to limit), or None: declined, nothing changed.
    nb::object update(nb::handle observer, nb::handle q, nb::handle v, nb::handle tau, nb::handle dt)
    {
      Sample s;
      if (!intake(observer, q, v, tau, dt, s))
        return nb::none();
      nb::object state;
      nb::object carry, effort;  // null: sample 0 (the kernel's carry becomes None)
      if (s.previous == Py_None)
      {
        state = initial(s);  // sample 0: the initial estimate, the kernel forgets its carry (_take, BackwardEuler.start)
        if (!state.is_valid())
          return nb::none();
      }
      else
      {
        const double * q0 = s.kept(0, nq_);
        const double * v0 = s.kept(1, nv_);
        const double * d0 = numbers(item(s.obs, keys_.state), nv_, false);
        if (q0 == nullptr || v0 == nullptr || d0 == nullptr)
          return nb::none();
        Fresh d(nv_);
        if (forward_)
        {
          if (!forward_step(q0, v0, s.v, s.tau0, d0, s.step, d.data))
            return nb::none();
        }
        else
        {
          Fresh x(nv_), e(nv_);
          if (!backward_step(q0, s.q, v0, s.v, s.tau0, d0, s.step, x.data, e.data))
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
      const bool start = s.previous == Py_None;
      return commit(s, state, Fresh(nq_, s.q).object, Fresh(nv_, s.v).object, [&] {
        if (start)  // the kernel's start(): backward Euler forgets its carry, forward Euler warns again
          set(kernel_, forward_ ? keys_.warned : keys_.carry, forward_ ? Py_False : Py_None);
        else if (!forward_)
        {
          set(kernel_, keys_.carry, carry.ptr());
          set(kernel_, keys_.last_effort, effort.ptr());
        }
      });
    }

  private:
    // E = tau - F(v) into e (Stepper::friction's terms); false: declined (an attribute of an unexpected kind).
    bool effort_into(const double * tau, const double * v, double * e)
    {
      const double * f = nullptr;
      if (!friction(v, f_.data(), f))
        return false;
      for (std::size_t j = 0; j < nv_; ++j)
        e[j] = f == nullptr ? tau[j] : tau[j] - f[j];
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
      if (!provably_stable(M, alpha, shifted_, cholesky_))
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

    bool forward_;  // ForwardEuler's step (unfolded_: the plain model), else BackwardEuler's
    nb::object kernel_, kernel_object_;
    Model & unfolded_;
    Data & unfolded_data_;
    nb::object unfolded_objects_;  // keeps the unfolded model and data alive
    nb::object current_;
    Model * folded_ = nullptr;
    Data * folded_data_ = nullptr;
    Vector q_mid_, v_mid_, w_, u_, f_;
    Eigen::MatrixXd shifted_;  // D - (alpha/2 + delta) I, its upper triangle
    Eigen::LLT<Eigen::MatrixXd, Eigen::Upper> cholesky_;
  };
  } // namespace

  void add_update(nb::module_ & m)
  {
    import_numpy();
    m.def(
      "forward_unproven", &forward_unproven, nb::arg("model"), nb::arg("data"), nb::arg("Q"), nb::arg("alpha"),
      "The rows of a forward-Euler block (Q[k], alpha[k] = gain * dt_k) a Cholesky does not prove stable, in order.");
    nb::class_<NdobStepper> ndobstepper_class(
      m, "NdobStepper",
      "The NDOB's per-sample backward- or forward-Euler update in one call, on the observer's own state (update.cpp).");
    ndobstepper_class.def(
      nb::init<nb::handle, nb::handle, nb::handle, nb::handle, double, bool>(), nb::arg("kernel"), nb::arg("robot"),
      nb::arg("unfolded"), nb::arg("unfolded_data"), nb::arg("same_step"), nb::arg("forward"),
      "For an observer's BackwardEuler kernel (forward=False; its unfolded model and data) or ForwardEuler "
      "kernel (forward=True; its plain model and data), its robot (no unit blocks) and samples.SAME_STEP.");
    define_stepper_methods(ndobstepper_class);
  }
} // namespace nldob_kernels
