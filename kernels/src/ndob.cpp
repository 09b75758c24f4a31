// The loops of nldob's NDOB block kernels (nldob/observers/ndob_steps.py: _backward, _forward) in C++.
//
// nldob computes every term that does not depend on the estimate for a block with numpy and hands them
// here; each step is then one pinocchio::aba (the instantiation in libpinocchio_default, the one pin.aba
// calls) and a few elementwise operations written in the order numpy does them, so the results are
// nldob's Python kernels' to the last bit. No allocation per step.
#include "common.hpp"

#include <pinocchio/algorithm/aba.hpp>

namespace nldob_kernels
{
  namespace
  {
    // x_k = u - s_k S(u), u = x_{k-1} + r_k for each step: _backward of ndob_steps.py. With `alpha` (one per step)
    // the model's armature is set to armature + alpha_k before the ABA and its result scaled by alpha_k.
    void backward(
      nb::handle model_object,
      nb::handle data_object,
      ConstArray x0,
      ConstArray Q,
      ConstArray W,
      ConstArray R,
      std::optional<ConstArray> alpha,
      std::optional<ConstArray> armature,
      Array out)
    {
      Run run(model_object, data_object, Q);
      Model & model = run.model;
      const std::size_t nq = run.nq, nv = run.nv, s = run.steps;
      const double *q = run.q, *w = run.rows(W, "W"), *r = run.rows(R, "R");
      double * o = const_cast<double *>(run.rows(out, "out"));
      const double * x = rows_of(x0, 1, nv, "x");
      const double * a = nullptr;
      const double * base = nullptr;
      if (alpha.has_value() != armature.has_value())
        throw nb::value_error("alpha and armature go together");
      if (alpha)
      {
        a = rows_of(*alpha, 1, s, "alpha");
        base = rows_of(*armature, 1, nv, "armature");
      }
      Vector u(model.nv);
      for (std::size_t k = 0; k < s; ++k, q += nq, w += nv, r += nv, o += nv)
      {
        for (std::size_t j = 0; j < nv; ++j)
          u[j] = x[j] + r[j];
        if (a != nullptr)
          for (std::size_t j = 0; j < nv; ++j)
            model.armature[j] = base[j] + a[k];
        const Vector & solved =
          pinocchio::aba(model, run.data, ConstRef(ConstMap(q, nq)), ConstRef(ConstMap(w, nv)), ConstRef(u));
        if (a == nullptr)
          for (std::size_t j = 0; j < nv; ++j)
            o[j] = u[j] - solved[j];
        else
          for (std::size_t j = 0; j < nv; ++j)
            o[j] = u[j] - a[k] * solved[j];
        x = o;
      }
    }

    // d_k = ((u - s_k S0(u)) - E_k) + W_k, u = E_k + d_{k-1} for each step: _forward of ndob_steps.py. With `alpha`
    // (one per step) the ABA's result is scaled by alpha_k (the plain model's, not a folded one).
    void forward(
      nb::handle model_object,
      nb::handle data_object,
      ConstArray d0,
      ConstArray Q,
      ConstArray V,
      ConstArray E,
      ConstArray S,
      std::optional<ConstArray> alpha,
      Array out)
    {
      Run run(model_object, data_object, Q);
      const Model & model = run.model;
      const std::size_t nq = run.nq, nv = run.nv, s = run.steps;
      const double *q = run.q, *v = run.rows(V, "V"), *e = run.rows(E, "E"), *step = run.rows(S, "S");
      double * o = const_cast<double *>(run.rows(out, "out"));
      const double * d = rows_of(d0, 1, nv, "d");
      const double * a = alpha ? rows_of(*alpha, 1, s, "alpha") : nullptr;
      Vector u(model.nv);
      for (std::size_t k = 0; k < s; ++k, q += nq, v += nv, e += nv, step += nv, o += nv)
      {
        for (std::size_t j = 0; j < nv; ++j)
          u[j] = e[j] + d[j];
        const Vector & solved =
          pinocchio::aba(model, run.data, ConstRef(ConstMap(q, nq)), ConstRef(ConstMap(v, nv)), ConstRef(u));
        if (a == nullptr)
          for (std::size_t j = 0; j < nv; ++j)
            o[j] = ((u[j] - solved[j]) - e[j]) + step[j];
        else
          for (std::size_t j = 0; j < nv; ++j)
            o[j] = ((u[j] - a[k] * solved[j]) - e[j]) + step[j];
        d = o;
      }
    }
  } // namespace

  void add_ndob(nb::module_ & m)
  {
    m.def(
      "backward", &backward, nb::arg("model"), nb::arg("data"), nb::arg("x"), nb::arg("Q"), nb::arg("W"),
      nb::arg("R"), nb::arg("alpha").none(), nb::arg("armature").none(), nb::arg("out").noconvert(),
      "Backward-Euler steps into out (a row per step), from the carry x; alpha and armature: unfolded steps.");
    m.def(
      "forward", &forward, nb::arg("model"), nb::arg("data"), nb::arg("d"), nb::arg("Q"), nb::arg("V"),
      nb::arg("E"), nb::arg("S"), nb::arg("alpha").none(), nb::arg("out").noconvert(),
      "Forward-Euler steps into out (a row per step), from the estimate d; alpha: unfolded steps.");
  }
} // namespace nldob_kernels
