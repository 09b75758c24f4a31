// The Kalman momentum observer's step (nldob/observers/kalman.py) in C++: the momentum terms, the predict and
// the update of the (nv, nv) covariance blocks, one function for a block of steps and for one.
//
// State after sample k-1: the momentum estimate m, beta_{k-1}, the disturbance estimate r and the blocks
// P_pp, P_pd, P_dd. Step to sample k over dt with the paired torque tau (q = intensity, s_tau^2 = torque
// variance, Sigma_v = diag(velocity variance), all per coordinate; the diagonal additions on the diagonal):
//
//   p_k, beta_k  = momentum_terms.hpp at (q_k, v_k), friction subtracted from beta,
//   D            = crba(q_k) (libpinocchio_default's, the upper triangle, mirrored),
//   m^-          = m + dt ((tau + 0.5 (beta_{k-1} + beta_k)) + r),      innovation e = p_k - m^-,
//   P^-_pp       = P_pp + dt (P_pd + P_pd^T) + dt^2 P_dd + diag(q dt^3 / 3 + s_tau^2 dt dt),
//   P^-_pd       = P_pd + dt P_dd + diag(q dt dt / 2),      P^-_dd = P_dd + diag(q dt),
//   S            = P^-_pp + D Sigma_v D,
//   [X_p, X_d]   = S^-1 [P^-_pp, P^-_pd],   K_p = X_p^T,  K_d = X_d^T,
//   P_pp         = sym(P^-_pp - K_p P^-_pp),  P_pd = P^-_pd - K_p P^-_pd,  P_dd = sym(P^-_dd - K_d P^-_pd),
//   m            = m^- + K_p e,      r = r + K_d e,          sym(A) = 0.5 (A + A^T).
//
// S is solved by Eigen's LLT (Cholesky): S = P^-_pp + D Sigma_v D is symmetric positive definite (a
// covariance plus D Sigma_v D, D positive definite and Sigma_v > 0), so Cholesky exists, is backward stable
// without pivoting and costs half of an LU (Python's np.linalg.solve: LAPACK's gesv, an LU with partial
// pivoting); LDLT's pivoting buys nothing on a positive definite matrix. LLT reads S's lower triangle only.
// A step whose S is numerically not positive definite is refused (ValueError naming its row): the state
// outputs m1 .. DD1 are then not written (nldob discards the call's rows and keeps its state). Elementwise operations are in numpy's order, the products and the solve are
// Eigen's (not BLAS's and LAPACK's): the results equal Python's to rounding (tests/test_kernels_family.py).
// Every vector and matrix is allocated with the object (Kalman); a step allocates nothing on the heap (Eigen's
// product blocking lives on the stack at these sizes).
#include "momentum_terms.hpp"

#include <pinocchio/algorithm/crba.hpp>

#include <Eigen/Cholesky>

#include <cmath>

namespace nldob_kernels
{
  namespace
  {
    using Matrix = Eigen::MatrixXd;
    using RowMajor = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
    using RowMap = Eigen::Map<RowMajor>;
    using ConstRowMap = Eigen::Map<const RowMajor>;

    class Kalman : Handed
    {
    public:
      Kalman(
        nb::handle model_object,
        nb::handle data_object,
        ConstArray torque_variance,
        ConstArray velocity_variance,
        ConstArray intensity)
      : Handed(model_object, data_object)
      , terms_(model, data, "Kalman")
      , torque_(ConstMap(rows_of(torque_variance, 1, nv, "torque_variance"), model.nv))
      , velocity_(ConstMap(rows_of(velocity_variance, 1, nv, "velocity_variance"), model.nv))
      , intensity_(ConstMap(rows_of(intensity, 1, nv, "intensity"), model.nv))
      , m_(model.nv), b_(model.nv), predicted_(model.nv), innovation_(model.nv), product_(model.nv)
      , pp_(model.nv, model.nv), pd_(model.nv, model.nv), dd_(model.nv, model.nv)
      , D_(model.nv, model.nv), scaled_(model.nv, model.nv), S_(model.nv, model.nv)
      , solved_(model.nv, 2 * model.nv), gain_p_(model.nv, model.nv), gain_d_(model.nv, model.nv)
      , new_(model.nv, model.nv), llt_(model.nv)
      {
      }

      // The steps into the rows of Q (s rows) from the state m0, b0, r0, PP0, PD0, DD0 after the sample before:
      // r_k into out's rows, the state after the last row into m1, b1, PP1, PD1, DD1 (the inputs are only read).
      // F: the friction of each row, or none; T: the torque of each step; S: its length (s,).
      void run(
        ConstArray m0, ConstArray b0, ConstArray r0, ConstArray PP0, ConstArray PD0, ConstArray DD0,
        ConstArray Q, ConstArray V, std::optional<ConstArray> F, ConstArray T, ConstArray S,
        Array out, Array m1, Array b1, Array PP1, Array PD1, Array DD1)
      {
        const std::size_t s = Q.ndim() == 1 ? 1 : Q.shape(0);
        const double *q = rows_of(Q, s, nq, "Q"), *v = rows_of(V, s, nv, "V"), *tau = rows_of(T, s, nv, "T");
        const double *friction = F ? rows_of(*F, s, nv, "F") : nullptr, *step = rows_of(S, 1, s, "S");
        double * o = const_cast<double *>(rows_of(out, s, nv, "out"));
        const Eigen::Index n = model.nv;
        m_ = ConstMap(rows_of(m0, 1, nv, "m0"), n);
        b_ = ConstMap(rows_of(b0, 1, nv, "b0"), n);
        pp_ = ConstRowMap(rows_of(PP0, nv, nv, "PP0"), n, n);
        pd_ = ConstRowMap(rows_of(PD0, nv, nv, "PD0"), n, n);
        dd_ = ConstRowMap(rows_of(DD0, nv, nv, "DD0"), n, n);
        double *me = const_cast<double *>(rows_of(m1, 1, nv, "m1")), *be = const_cast<double *>(rows_of(b1, 1, nv, "b1"));
        double * ppe = const_cast<double *>(rows_of(PP1, nv, nv, "PP1"));
        double * pde = const_cast<double *>(rows_of(PD1, nv, nv, "PD1"));
        double * dde = const_cast<double *>(rows_of(DD1, nv, nv, "DD1"));
        const double * r = rows_of(r0, 1, nv, "r0");
        for (std::size_t k = 0; k < s; ++k, q += nq, v += nv, tau += nv, o += nv)
        {
          this->step(q, v, friction, tau, step[k], r, o, k);
          if (friction != nullptr)
            friction += nv;
          r = o;
        }
        Map(me, n) = m_;
        Map(be, n) = b_;
        RowMap(ppe, n, n) = pp_;
        RowMap(pde, n, n) = pd_;
        RowMap(dde, n, n) = dd_;
      }

    private:
      // One step (the comment at the top): the estimate into o from r; m_, b_ and the blocks replaced.
      void step(
        const double * q, const double * v, const double * f, const double * tau, double dt, const double * r,
        double * o, std::size_t k)
      {
        const Eigen::Index n = model.nv;
        terms_.compute(q, v, f);
        const Vector &p = terms_.p, &beta = terms_.beta;
        const Matrix & M = pinocchio::crba(model, data, ConstRef(ConstMap(q, static_cast<Eigen::Index>(nq))));
        D_ = M;
        D_.triangularView<Eigen::StrictlyLower>() = M.transpose();
        for (Eigen::Index j = 0; j < n; ++j)
        {
          predicted_[j] = m_[j] + dt * ((tau[j] + 0.5 * (b_[j] + beta[j])) + r[j]);
          innovation_[j] = p[j] - predicted_[j];
        }
        // predict (in place: elementwise, each entry from the old ones at its own place and P_pd's mirror)
        const double dt2 = dt * dt, dt3 = std::pow(dt, 3.0);
        pp_ = pp_ + dt * (pd_ + pd_.transpose()) + dt2 * dd_;
        pd_ = pd_ + dt * dd_;
        for (Eigen::Index j = 0; j < n; ++j)
        {
          pp_(j, j) += intensity_[j] * dt3 / 3.0 + torque_[j] * dt * dt;
          pd_(j, j) += intensity_[j] * dt * dt / 2.0;
          dd_(j, j) += intensity_[j] * dt;
        }
        // update
        scaled_.noalias() = D_ * velocity_.asDiagonal();
        S_.noalias() = scaled_ * D_;
        S_ += pp_;
        llt_.compute(S_);
        if (llt_.info() != Eigen::Success)
          throw nb::value_error(
            ("the Kalman step into row " + std::to_string(k)
             + ": S = P_pp + D Sigma_v D is not positive definite to working precision")
              .c_str());
        solved_.leftCols(n) = pp_;
        solved_.rightCols(n) = pd_;
        llt_.solveInPlace(solved_);
        gain_p_ = solved_.leftCols(n).transpose();
        gain_d_ = solved_.rightCols(n).transpose();
        new_.noalias() = dd_ - gain_d_ * pd_; // before P_pd changes
        dd_ = 0.5 * (new_ + new_.transpose());
        new_.noalias() = pp_ - gain_p_ * pp_;
        pp_ = 0.5 * (new_ + new_.transpose());
        scaled_.noalias() = pd_ - gain_p_ * pd_;
        pd_ = scaled_;
        product_.noalias() = gain_p_ * innovation_;
        for (Eigen::Index j = 0; j < n; ++j)
          m_[j] = predicted_[j] + product_[j];
        product_.noalias() = gain_d_ * innovation_;
        for (Eigen::Index j = 0; j < n; ++j)
          o[j] = r[j] + product_[j];
        b_ = beta;
      }

      MomentumTerms terms_;
      const Vector torque_, velocity_, intensity_;
      Vector m_, b_, predicted_, innovation_, product_;
      Matrix pp_, pd_, dd_, D_, scaled_, S_, solved_, gain_p_, gain_d_, new_;
      Eigen::LLT<Matrix> llt_;
    };
  } // namespace

  void add_kalman(nb::module_ & m)
  {
    nb::class_<Kalman>(m, "Kalman", "The Kalman momentum observer's steps on a pin.Model and its pin.Data.")
      .def(
        nb::init<nb::handle, nb::handle, ConstArray, ConstArray, ConstArray>(), nb::arg("model"), nb::arg("data"),
        nb::arg("torque_variance"), nb::arg("velocity_variance"), nb::arg("intensity"),
        "Bind the model, a pin.Data of it the steps write into (both kept alive) and the noise figures (nv,) each.")
      .def(
        "run", &Kalman::run, nb::arg("m0"), nb::arg("b0"), nb::arg("r0"), nb::arg("PP0"), nb::arg("PD0"),
        nb::arg("DD0"), nb::arg("Q"), nb::arg("V"), nb::arg("F").none(), nb::arg("T"), nb::arg("S"),
        nb::arg("out").noconvert(), nb::arg("m1").noconvert(), nb::arg("b1").noconvert(),
        nb::arg("PP1").noconvert(), nb::arg("PD1").noconvert(), nb::arg("DD1").noconvert(),
        "The steps into out (a row per step) from the state (m0, b0, r0, PP0, PD0, DD0); the last state into "
        "m1, b1, PP1, PD1, DD1.");
  }
} // namespace nldob_kernels
