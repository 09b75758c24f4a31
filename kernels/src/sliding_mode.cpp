// The super-twisting momentum observer's step (nldob/observers/sliding_mode.py) in C++: the momentum terms
// (momentum_terms.hpp), the step's residual and the implicit super-twisting step, elementwise in numpy's order.
//
// Step from sample k-1 to k over dt, per coordinate (e: the momentum error, s: sigma, the estimate):
//   d   = (p_k - p_{k-1}) / dt - tau_{k-1} - 0.5 (beta_{k-1} + beta_k),
//   a   = e + dt (d - s),   floor = dt dt k2,   inside = |a| <= floor,   excess = inside ? 0 : |a| - floor,
//   x   = 2 excess / (dt k1 + sqrt((dt k1)^2 + 4 excess)),
//   e   = inside ? 0 : (sgn a x) x,   s = s + (dt k2) (inside ? a / floor : sgn a).
// The step bounds sigma's change, so an overflow of the terms would not show in the estimate: a row whose
// terms are not finite (sum(p) + sum(beta), as residual.check_terms) stops the run; run() returns the rows
// done and the caller refuses the call. Every vector is allocated with the object (SlidingMode).
#include "momentum_terms.hpp"

#include <cmath>

namespace nldob_kernels
{
  namespace
  {
    class SlidingMode : Handed
    {
    public:
      SlidingMode(nb::handle model_object, nb::handle data_object, ConstArray k1, ConstArray k2)
      : Handed(model_object, data_object)
      , terms_(model, data, "sliding-mode")
      , k1_(ConstMap(rows_of(k1, 1, nv, "k1"), model.nv))
      , k2_(ConstMap(rows_of(k2, 1, nv, "k2"), model.nv))
      , e_(model.nv)
      , s_(model.nv)
      {
      }

      // The steps into the rows of Q (s rows) from p0, b0, e0, s0 of the sample before: sigma into out's rows,
      // the last p, beta, e and sigma into p1, b1, e1, s1. T: the torque of each step; S: its length (s,).
      // Returns the rows done: s, or the first row whose terms are not finite (then p1 .. s1 are not written).
      std::size_t run(
        ConstArray p0, ConstArray b0, ConstArray e0, ConstArray s0, ConstArray Q, ConstArray V,
        std::optional<ConstArray> F, ConstArray T, ConstArray S, Array out, Array p1, Array b1, Array e1, Array s1)
      {
        const std::size_t s = Q.ndim() == 1 ? 1 : Q.shape(0);
        const double *q = rows_of(Q, s, nq, "Q"), *v = rows_of(V, s, nv, "V"), *tau = rows_of(T, s, nv, "T");
        const double *friction = F ? rows_of(*F, s, nv, "F") : nullptr, *step = rows_of(S, 1, s, "S");
        double * o = const_cast<double *>(rows_of(out, s, nv, "out"));
        const Eigen::Index n = model.nv;
        const double *pb = rows_of(p0, 1, nv, "p0"), *bb = rows_of(b0, 1, nv, "b0");
        e_ = ConstMap(rows_of(e0, 1, nv, "e0"), n);
        s_ = ConstMap(rows_of(s0, 1, nv, "s0"), n);
        double *pe = const_cast<double *>(rows_of(p1, 1, nv, "p1")), *be = const_cast<double *>(rows_of(b1, 1, nv, "b1"));
        double *ee = const_cast<double *>(rows_of(e1, 1, nv, "e1")), *se = const_cast<double *>(rows_of(s1, 1, nv, "s1"));
        const Vector &p = terms_.p, &beta = terms_.beta;
        for (std::size_t k = 0; k < s; ++k, q += nq, v += nv, tau += nv, o += nv)
        {
          terms_.compute(q, v, friction);
          if (friction != nullptr)
            friction += nv;
          double momentum = 0.0, balance = 0.0;
          for (Eigen::Index j = 0; j < n; ++j)
          {
            momentum += p[j];
            balance += beta[j];
          }
          if (!std::isfinite(momentum + balance))
            return k;
          const double dt = step[k];
          for (Eigen::Index j = 0; j < n; ++j)
          {
            const auto J = static_cast<std::size_t>(j);
            const double residual = (p[j] - pb[J]) / dt - tau[J] - 0.5 * (bb[J] + beta[j]);
            const double a = e_[j] + dt * (residual - s_[j]);
            const double size = std::fabs(a), floor = dt * dt * k2_[j];
            const bool inside = size <= floor;
            const double excess = inside ? 0.0 : size - floor;
            const double slope = dt * k1_[j];
            const double root = 2.0 * excess / (slope + std::sqrt(slope * slope + 4.0 * excess));
            const double sign = std::isnan(a) ? a : (a > 0.0 ? 1.0 : (a < 0.0 ? -1.0 : 0.0)); // np.sign
            e_[j] = inside ? 0.0 : sign * root * root;
            s_[j] = s_[j] + dt * k2_[j] * (inside ? a / floor : sign);
            o[J] = s_[j];
          }
          for (std::size_t j = 0; j < nv; ++j)
          {
            pe[j] = p[static_cast<Eigen::Index>(j)];
            be[j] = beta[static_cast<Eigen::Index>(j)];
          }
          pb = pe;
          bb = be;
        }
        Map(ee, n) = e_;
        Map(se, n) = s_;
        return s;
      }

    private:
      MomentumTerms terms_;
      const Vector k1_, k2_;
      Vector e_, s_;
    };
  } // namespace

  void add_sliding_mode(nb::module_ & m)
  {
    nb::class_<SlidingMode>(
      m, "SlidingMode", "The super-twisting momentum observer's steps on a pin.Model and its pin.Data.")
      .def(
        nb::init<nb::handle, nb::handle, ConstArray, ConstArray>(), nb::arg("model"), nb::arg("data"),
        nb::arg("k1"), nb::arg("k2"),
        "Bind the model and a pin.Data of it the steps write into (both kept alive), and the gains (nv,) each.")
      .def(
        "run", &SlidingMode::run, nb::arg("p0"), nb::arg("b0"), nb::arg("e0"), nb::arg("s0"), nb::arg("Q"),
        nb::arg("V"), nb::arg("F").none(), nb::arg("T"), nb::arg("S"), nb::arg("out").noconvert(),
        nb::arg("p1").noconvert(), nb::arg("b1").noconvert(), nb::arg("e1").noconvert(), nb::arg("s1").noconvert(),
        "The steps into out (a row per step) from p0, b0, e0, s0; the last state into p1, b1, e1, s1. The rows "
        "done: all, or the first whose terms are not finite.");
  }
} // namespace nldob_kernels
