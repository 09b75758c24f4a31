// The NDOB's zero-order-hold ("exact") step (nldob/observers/ndob_steps.py: Exact.step) in C++.
//
// Step k, from the estimate d0 at sample k-1, with D, C v + G taken at the step's midpoint (q~, v~):
//
//   v~ = 0.5 (v0 + v1),  E = tau0 - F(v~),  F(v) = b v + f_c sgn(v)   (the terms that are not all zero)
//   r  = D ((v1 - v0) / dt) + nle(q~, v~) - E                          (the finite-difference residual)
//   D  = U diag(lambda) U^T                                            (Eigen's SelfAdjointEigenSolver)
//   g  = -expm1((-c dt) / lambda)                                      (1 - exp(-alpha / lambda))
//   d1 = d0 + U (g .* (U^T (r - d0)))                                  (d0 + (I - exp(-alpha D^-1)) (r - d0))
//
// D is pinocchio::crba and nle pinocchio::nonLinearEffects, the instantiations in libpinocchio_default that
// pin.crba and pin.nonLinearEffects call (crba fills the upper triangle only: the lower is copied from it
// before the eigensolver, which reads the lower). The elementwise operations are numpy's, in its order; the
// products with D and U and the eigendecomposition are Eigen's, not numpy's BLAS and LAPACK, so the
// results differ from the Python kernel's in the last bits (tests/test_kernels_exact.py bounds them); so do
// numpy's expm1 (SIMD loops) and the C library's, by an ulp for a few percent of arguments.
// Every vector and matrix is allocated once, with the kernel object (eigen_decompose: not even Eigen's workspace).
//
// ExactStepper: the per-sample update of an "exact" NDOB in one C++ call (base.py's update -> _update_one ->
// _take with Exact.step's compiled branch), on the Python observer's own state as stepper.hpp says (its
// intake, decline rules and commit). Its step is the observer's kernel's own ExactKernel::step (the object
// Exact.kernel holds, its work space and pin.Data), the function Exact.step and Exact.run call: update,
// update_block and estimate are the same bits. q~ = (q0 + q1) / 2 (RobotModel.midpoint of a vector space:
// robots with unit blocks get no stepper). Besides Stepper's, a call declines a step whose estimate is not
// finite (an overflow, or the eigensolver not converging: the Python path raises NonFiniteError naming the
// inputs). The arrays handed back are the only allocations.
#include "stepper.hpp"

#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/rnea.hpp>

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <limits>

namespace nldob_kernels
{
  namespace
  {
    using Matrix = Eigen::MatrixXd;  // sign: np.sign (stepper.hpp)

    // The zero-order-hold kernel of one model: its pin.Model and pin.Data (kept alive) and the work space.
    class ExactKernel
    {
    public:
      ExactKernel(nb::object model_object, nb::object data_object)
      : model_object_(model_object)
      , data_object_(data_object)
      , model_(extract<Model>(model_object_, "Model"))
      , data_(extract<Data>(data_object_, "Data"))
      , nv_(static_cast<std::size_t>(model_.nv))
      , v_(model_.nv)
      , effort_(model_.nv)
      , acceleration_(model_.nv)
      , residual_(model_.nv)
      , projected_(model_.nv)
      , D_(model_.nv, model_.nv)
      , U_(model_.nv, model_.nv)
      , lambda_(model_.nv)
      , subdiagonal_(std::max(model_.nv - 1, 1))
      , householder_(std::max(model_.nv - 1, 1))
      , work_(model_.nv)
#if !(EIGEN_VERSION_AT_LEAST(3, 4, 0) && !EIGEN_VERSION_AT_LEAST(3, 5, 0))
      , solver_(model_.nv)
#endif
      {
      }

      Eigen::Index nv() const
      {
        return model_.nv;
      }

      // The steps between rows: step k from (Q[k] the midpoint configuration, V0[k], V1[k], T[k], S[k]) and the
      // estimate before it (d0, then out[k - 1]) into out[k]. viscous, coulomb: the friction terms (None: left out).
      void run(
        ConstArray d0,
        ConstArray Q,
        ConstArray V0,
        ConstArray V1,
        ConstArray T,
        ConstArray S,
        double gain,
        std::optional<ConstArray> viscous,
        std::optional<ConstArray> coulomb,
        Array out)
      {
        const std::size_t steps = Q.ndim() == 1 ? 1 : Q.shape(0);
        const std::size_t nq = static_cast<std::size_t>(model_.nq);
        const double * q = rows_of(Q, steps, nq, "Q");
        const double *v0 = rows_of(V0, steps, nv_, "V0"), *v1 = rows_of(V1, steps, nv_, "V1");
        const double * tau = rows_of(T, steps, nv_, "T");
        const double * dt = rows_of(S, 1, steps, "S");
        double * o = const_cast<double *>(rows_of(out, steps, nv_, "out"));
        const double * d = rows_of(d0, 1, nv_, "d");
        const double * b = viscous ? rows_of(*viscous, 1, nv_, "viscous") : nullptr;
        const double * f = coulomb ? rows_of(*coulomb, 1, nv_, "coulomb") : nullptr;
        for (std::size_t k = 0; k < steps; ++k, q += nq, v0 += nv_, v1 += nv_, tau += nv_, o += nv_)
        {
          step(q, v0, v1, tau, dt[k], gain, b, f, d, o);
          d = o;
        }
      }

      // One step (1-d arrays) over dt seconds: what Exact.step calls for update.
      void one(
        ConstArray d0,
        ConstArray q,
        ConstArray v0,
        ConstArray v1,
        ConstArray tau,
        double dt,
        double gain,
        std::optional<ConstArray> viscous,
        std::optional<ConstArray> coulomb,
        Array out)
      {
        const double * b = viscous ? rows_of(*viscous, 1, nv_, "viscous") : nullptr;
        const double * f = coulomb ? rows_of(*coulomb, 1, nv_, "coulomb") : nullptr;
        step(
          rows_of(q, 1, static_cast<std::size_t>(model_.nq), "q"), rows_of(v0, 1, nv_, "v0"),
          rows_of(v1, 1, nv_, "v1"), rows_of(tau, 1, nv_, "tau"), dt, gain, b, f, rows_of(d0, 1, nv_, "d"),
          const_cast<double *>(rows_of(out, 1, nv_, "out")));
      }

      // Step k from the midpoint configuration q, velocities v0 and v1, torque tau over dt seconds, the friction
      // coefficients b, f (nullptr: the term left out) and the estimate d0 into d1 (NaN: not finite).
      void step(
        const double * q,
        const double * v0,
        const double * v1,
        const double * tau,
        double dt,
        double gain,
        const double * b,
        const double * f,
        const double * d0,
        double * d1)
      {
        const std::size_t n = nv_;
        for (std::size_t j = 0; j < n; ++j)
        {
          v_[j] = 0.5 * (v0[j] + v1[j]);
          if (b != nullptr && f != nullptr)
            effort_[j] = tau[j] - (b[j] * v_[j] + f[j] * sign(v_[j]));
          else if (b != nullptr)
            effort_[j] = tau[j] - b[j] * v_[j];
          else if (f != nullptr)
            effort_[j] = tau[j] - f[j] * sign(v_[j]);
          else
            effort_[j] = tau[j];
          acceleration_[j] = (v1[j] - v0[j]) / dt;
        }
        const ConstMap configuration(q, model_.nq);
        const Matrix & M = pinocchio::crba(model_, data_, ConstRef(configuration));
        D_ = M;
        D_.triangularView<Eigen::StrictlyLower>() = M.transpose();
        const Vector & nle = pinocchio::nonLinearEffects(model_, data_, ConstRef(configuration), ConstRef(v_));
        residual_.noalias() = D_ * acceleration_;
        for (std::size_t j = 0; j < n; ++j)
          residual_[j] = (residual_[j] + nle[j]) - effort_[j] - d0[j];  // r - d0
        if (!eigen_decompose())  // not finite: the caller rejects the step
        {
          for (std::size_t j = 0; j < n; ++j)
            d1[j] = std::numeric_limits<double>::quiet_NaN();
          return;
        }
        const Matrix & U = U_;
        const Vector & lambda = lambda_;
        projected_.noalias() = U.transpose() * residual_;
        const double rate = -gain * dt;
        for (std::size_t j = 0; j < n; ++j)
          projected_[j] *= -std::expm1(rate / lambda[j]);
        residual_.noalias() = U * projected_;
        for (std::size_t j = 0; j < n; ++j)
          d1[j] = d0[j] + residual_[j];
      }

    private:
      // D = U diag(lambda) U^T into U_, lambda_ (ascending): what Eigen's SelfAdjointEigenSolver::compute does
      // (scale to [-1, 1], Householder tridiagonalization, implicit symmetric QR), the same bits, but with the
      // Householder workspace preallocated: compute() allocates one vector per call. Other Eigen versions: compute().
      bool eigen_decompose()
      {
#if EIGEN_VERSION_AT_LEAST(3, 4, 0) && !EIGEN_VERSION_AT_LEAST(3, 5, 0)
        const Eigen::Index n = D_.rows();
        if (n == 1)
        {
          lambda_[0] = D_(0, 0);
          U_(0, 0) = 1.0;
          return std::isfinite(lambda_[0]);
        }
        U_ = D_.triangularView<Eigen::Lower>();
        double scale = U_.cwiseAbs().maxCoeff();
        if (scale == 0.0)
          scale = 1.0;
        U_.triangularView<Eigen::Lower>() /= scale;
        Eigen::internal::tridiagonalization_inplace(U_, householder_);
        lambda_ = U_.diagonal();
        subdiagonal_ = U_.diagonal<-1>();
        Eigen::HouseholderSequence<Matrix, Vector>(U_, householder_).setLength(n - 1).setShift(1).evalTo(U_, work_);
        const Eigen::ComputationInfo info = Eigen::internal::computeFromTridiagonal_impl(
          lambda_, subdiagonal_, Eigen::SelfAdjointEigenSolver<Matrix>::m_maxIterations, true, U_);
        lambda_ *= scale;
        return info == Eigen::Success;
#else
        solver_.compute(D_, Eigen::ComputeEigenvectors);
        if (solver_.info() != Eigen::Success)
          return false;
        U_ = solver_.eigenvectors();
        lambda_ = solver_.eigenvalues();
        return true;
#endif
      }

      nb::object model_object_, data_object_;
      Model & model_;
      Data & data_;
      std::size_t nv_;
      Vector v_, effort_, acceleration_, residual_, projected_;
      Matrix D_, U_;
      Vector lambda_, subdiagonal_, householder_, work_;
#if !(EIGEN_VERSION_AT_LEAST(3, 4, 0) && !EIGEN_VERSION_AT_LEAST(3, 5, 0))
      Eigen::SelfAdjointEigenSolver<Matrix> solver_;
#endif
    };

    // The compiled kernel an Exact (its instance dictionary) holds in its attribute kernel.
    nb::object compiled_of(const nb::object & kernel)
    {
      PyObject * found = item(kernel, interned("kernel"));
      if (found == nullptr || !nb::isinstance<ExactKernel>(nb::handle(found)))
        throw nb::type_error("ExactStepper: kernel.kernel is not an nldob_kernels.Exact");
      return nb::borrow(found);
    }

    // The "exact" NDOB's per-sample update on the observer's own state (above; stepper.hpp).
    class ExactStepper : public Stepper
    {
    public:
      ExactStepper(nb::handle kernel, nb::handle robot, nb::handle model, double same_step)
      : Stepper(robot, static_cast<std::size_t>(extract<Model>(model, "Model").nq),
                static_cast<std::size_t>(extract<Model>(model, "Model").nv), same_step)
      , kernel_(dict_of(kernel))
      , exact_object_(compiled_of(kernel_))
      , exact_(nb::cast<ExactKernel &>(exact_object_))
      , q_mid_(nq_)
      {
        if (nq_ != nv_)
          throw nb::value_error("ExactStepper: the robot has unit blocks (nq != nv): the Python path updates it");
        if (static_cast<std::size_t>(exact_.nv()) != nv_)
          throw nb::value_error("ExactStepper: the kernel's Exact is not of this model");
      }

      // The estimate at this sample (a new array, clipped to limit), or None: declined, nothing changed.
      nb::object update(nb::handle observer, nb::handle q, nb::handle v, nb::handle tau, nb::handle dt)
      {
        Sample s;
        if (!intake(observer, q, v, tau, dt, s))
          return nb::none();
        nb::object state;
        if (s.previous == Py_None)
          state = initial(s);  // sample 0: the initial estimate (Exact.start carries nothing)
        else
        {
          const double * q0 = s.kept(0, nq_);
          const double * v0 = s.kept(1, nv_);
          const double * d0 = numbers(item(s.obs, keys_.state), nv_, false);
          const double gain = float_of(item(kernel_, keys_.gain));  // Exact.gain, what Exact.step passes
          const double *viscous, *coulomb;
          if (q0 == nullptr || v0 == nullptr || d0 == nullptr || !std::isfinite(gain) || !friction_terms(viscous, coulomb))
            return nb::none();
          for (std::size_t j = 0; j < nq_; ++j)
            q_mid_[j] = 0.5 * (q0[j] + s.q[j]);  // RobotModel.midpoint: half * (q0 + q1)
          Fresh d(nv_);
          exact_.step(q_mid_.data(), v0, s.v, s.tau0, s.step, gain, viscous, coulomb, d0, d.data);
          if (!finite(d.data, nv_))  // an overflow: the Python path raises NonFiniteError naming the inputs
            return nb::none();
          state = std::move(d.object);
        }
        if (!state.is_valid())
          return nb::none();
        return commit(s, state, Fresh(nq_, s.q).object, Fresh(nv_, s.v).object, [] {});
      }

    private:
      nb::object kernel_;  // the Python Exact's instance dictionary
      nb::object exact_object_;  // its compiled ExactKernel (Exact.kernel), kept alive
      ExactKernel & exact_;
      Vector q_mid_;
    };
  } // namespace

  void add_exact(nb::module_ & m)
  {
    import_numpy();
    nb::class_<ExactKernel>(m, "Exact", "The NDOB's zero-order-hold step for one pin.Model and its pin.Data.")
      .def(nb::init<nb::object, nb::object>(), nb::arg("model"), nb::arg("data"))
      .def(
        "run", &ExactKernel::run, nb::arg("d"), nb::arg("Q"), nb::arg("V0"), nb::arg("V1"), nb::arg("T"),
        nb::arg("S"), nb::arg("gain"), nb::arg("viscous").none(), nb::arg("coulomb").none(),
        nb::arg("out").noconvert(),
        "Exact steps into out (a row per step, or one step's vector) from the estimate d: step k at the midpoint "
        "configuration Q[k] between velocities V0[k] and V1[k], with torque T[k] over S[k] seconds.")
      .def(
        "step", &ExactKernel::one, nb::arg("d"), nb::arg("q"), nb::arg("v0"), nb::arg("v1"), nb::arg("tau"),
        nb::arg("dt"), nb::arg("gain"), nb::arg("viscous").none(), nb::arg("coulomb").none(),
        nb::arg("out").noconvert(), "One exact step into out from the estimate d (the vectors of run's rows).");
    nb::class_<ExactStepper> exactstepper_class(
      m, "ExactStepper", "The exact NDOB's per-sample update in one call, on the observer's own state (exact.cpp).");
    exactstepper_class.def(
      nb::init<nb::handle, nb::handle, nb::handle, double>(), nb::arg("kernel"), nb::arg("robot"), nb::arg("model"),
      nb::arg("same_step"),
      "For an observer's Exact kernel (its compiled Exact in kernel.kernel; model: its pin.Model), its robot (no "
      "unit blocks) and samples.SAME_STEP.");
    define_stepper_methods(exactstepper_class);
  }
} // namespace nldob_kernels
