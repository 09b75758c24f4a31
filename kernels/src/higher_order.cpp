// The higher-order momentum observer's step (nldob/observers/higher_order.py) in C++: the momentum terms
// (momentum_terms.hpp), the step's residual and the order-n filter in its zero-order hold.
//
// Step from sample k-1 to k over dt, per coordinate j (x_j: the filter state of coordinate j, n numbers):
//   d_k = (p_k - p_{k-1}) / dt - tau_{k-1} - 0.5 (beta_{k-1} + beta_k)    (momentum_steps.residual's order),
//   x_j <- Phi x_j + Gamma d_k,j,        estimate_j = C . x_j,
// with (Phi, Gamma, C) of higher_order.zero_order_hold for the step length (one per call: the caller splits a
// block into runs of equal steps). The sums run over l = 0 .. n-1 in order; Python's are BLAS products, so the
// results equal Python's to rounding (tests/test_kernels_family.py). Order 1 is the momentum kernel's filter
// (nldob runs Momentum.run for it). The workspace is allocated with the object (HigherOrder).
#include "momentum_terms.hpp"

namespace nldob_kernels
{
  namespace
  {
    class HigherOrder : Handed
    {
    public:
      HigherOrder(nb::handle model_object, nb::handle data_object, std::size_t order)
      : Handed(model_object, data_object)
      , order_(order)
      , terms_(model, data, "higher-order")
      , x_(order * nv)
      , next_(order)
      {
        if (order < 1)
          throw nb::value_error(("order must be at least 1, got " + std::to_string(order)).c_str());
      }

      // The steps into the rows of Q (s rows) from p0, b0 and the filter state X0 (order, nv) of the sample
      // before: the estimates into out's rows, p, beta and the state after the last row into p1, b1 and X1.
      // T: the torque of each step; S: its length (s,); Phi (order, order), Gamma and C (order,): the hold's.
      void run(
        ConstArray p0, ConstArray b0, ConstArray X0, ConstArray Q, ConstArray V, std::optional<ConstArray> F,
        ConstArray T, ConstArray S, ConstArray Phi, ConstArray Gamma, ConstArray C, Array out, Array p1, Array b1,
        Array X1)
      {
        const std::size_t s = Q.ndim() == 1 ? 1 : Q.shape(0), n = order_;
        const double *q = rows_of(Q, s, nq, "Q"), *v = rows_of(V, s, nv, "V"), *tau = rows_of(T, s, nv, "T");
        const double *friction = F ? rows_of(*F, s, nv, "F") : nullptr, *step = rows_of(S, 1, s, "S");
        const double *phi = rows_of(Phi, n, n, "Phi"), *gamma = rows_of(Gamma, 1, n, "Gamma"), *c = rows_of(C, 1, n, "C");
        double * o = const_cast<double *>(rows_of(out, s, nv, "out"));
        const double *pb = rows_of(p0, 1, nv, "p0"), *bb = rows_of(b0, 1, nv, "b0");
        const double * x0 = rows_of(X0, n, nv, "X0");
        double *pe = const_cast<double *>(rows_of(p1, 1, nv, "p1")), *be = const_cast<double *>(rows_of(b1, 1, nv, "b1"));
        double * xe = const_cast<double *>(rows_of(X1, n, nv, "X1"));
        for (std::size_t i = 0; i < n * nv; ++i)
          x_[static_cast<Eigen::Index>(i)] = x0[i]; // row i of X: x_[i * nv + j]
        const Vector &p = terms_.p, &beta = terms_.beta;
        for (std::size_t k = 0; k < s; ++k, q += nq, v += nv, tau += nv, o += nv)
        {
          terms_.compute(q, v, friction);
          if (friction != nullptr)
            friction += nv;
          const double dt = step[k];
          for (std::size_t j = 0; j < nv; ++j)
          {
            const auto J = static_cast<Eigen::Index>(j);
            const double residual = (p[J] - pb[j]) / dt - tau[j] - 0.5 * (bb[j] + beta[J]);
            for (std::size_t i = 0; i < n; ++i)
            {
              double sum = 0.0;
              for (std::size_t l = 0; l < n; ++l)
                sum += phi[i * n + l] * x_[static_cast<Eigen::Index>(l * nv + j)];
              next_[static_cast<Eigen::Index>(i)] = sum + gamma[i] * residual;
            }
            double estimate = 0.0;
            for (std::size_t i = 0; i < n; ++i)
            {
              x_[static_cast<Eigen::Index>(i * nv + j)] = next_[static_cast<Eigen::Index>(i)];
              estimate += c[i] * next_[static_cast<Eigen::Index>(i)];
            }
            o[j] = estimate;
          }
          for (std::size_t j = 0; j < nv; ++j)
          {
            pe[j] = p[static_cast<Eigen::Index>(j)];
            be[j] = beta[static_cast<Eigen::Index>(j)];
          }
          pb = pe;
          bb = be;
        }
        for (std::size_t i = 0; i < n * nv; ++i)
          xe[i] = x_[static_cast<Eigen::Index>(i)];
      }

    private:
      std::size_t order_;
      MomentumTerms terms_;
      Vector x_, next_;
    };
  } // namespace

  void add_higher_order(nb::module_ & m)
  {
    nb::class_<HigherOrder>(
      m, "HigherOrder", "The higher-order momentum observer's steps (order >= 2) on a pin.Model and its pin.Data.")
      .def(
        nb::init<nb::handle, nb::handle, std::size_t>(), nb::arg("model"), nb::arg("data"), nb::arg("order"),
        "Bind the model and a pin.Data of it the steps write into (both kept alive), for a filter of `order`.")
      .def(
        "run", &HigherOrder::run, nb::arg("p0"), nb::arg("b0"), nb::arg("X0"), nb::arg("Q"), nb::arg("V"),
        nb::arg("F").none(), nb::arg("T"), nb::arg("S"), nb::arg("Phi"), nb::arg("Gamma"), nb::arg("C"),
        nb::arg("out").noconvert(), nb::arg("p1").noconvert(), nb::arg("b1").noconvert(),
        nb::arg("X1").noconvert(),
        "The steps into out (a row per step) from p0, b0, X0; the last p, beta and filter state into p1, b1, X1.");
  }
} // namespace nldob_kernels
