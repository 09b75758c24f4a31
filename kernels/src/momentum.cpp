// The generalized-momentum observer's step (nldob/observers/momentum_steps.py) in C++: its terms in one O(n)
// pass, its residual and its filter.
//
// Terms: p = D v and beta = C^T v - G - F in one O(n) pass (momentum_terms.hpp, shared with kalman.cpp).
//
// Step from sample k-1 to k, elementwise in the order of momentum_steps.residual and filtered:
//   beta_k = (C^T v - G) - F,   d_k = (p_k - p_{k-1}) / dt_k - tau_{k-1} - 0.5 (beta_{k-1} + beta_k),
//   r_k = keep_k r_{k-1} + gain_k d_k.
// The workspace is allocated once per observer (Momentum), nothing per sample.
#include "momentum_terms.hpp"

namespace nldob_kernels
{
  namespace
  {
    class Momentum
    {
    public:
      Momentum(nb::handle model_object, nb::handle data_object)
      : model_object_(nb::borrow(model_object))
      , data_object_(nb::borrow(data_object))
      , model_(extract<Model>(model_object, "Model"))
      , data_(extract<Data>(data_object, "Data"))
      , nq_(static_cast<std::size_t>(model_.nq))
      , nv_(static_cast<std::size_t>(model_.nv))
      , terms_(model_, data_, "momentum")
      , p_(terms_.p)
      , beta_(terms_.beta)
      {
      }

      // p and beta = C^T v - G - F of one sample into p and b (F: friction, or none).
      void terms(ConstArray q, ConstArray v, std::optional<ConstArray> f, Array p, Array b)
      {
        const double * friction = f ? rows_of(*f, 1, nv_, "f") : nullptr;
        compute(rows_of(q, 1, nq_, "q"), rows_of(v, 1, nv_, "v"), friction);
        copy(p_, p, "p");
        copy(beta_, b, "b");
      }

      // The steps into the rows of Q (s rows) from the sample before, whose p and beta are p0 and b0 and whose
      // estimate is r0: r_k into out's rows, p and beta of the last row into p1 and b1. T: the torque of each
      // step; S: its length (s,); G and K: the filter's gain and 1 - gain, one row for every step or one per step.
      void run(
        ConstArray p0,
        ConstArray b0,
        ConstArray r0,
        ConstArray Q,
        ConstArray V,
        std::optional<ConstArray> F,
        ConstArray T,
        ConstArray S,
        ConstArray G,
        ConstArray K,
        Array out,
        Array p1,
        Array b1)
      {
        const std::size_t s = Q.ndim() == 1 ? 1 : Q.shape(0);
        const double *q = rows_of(Q, s, nq_, "Q"), *v = rows_of(V, s, nv_, "V"), *tau = rows_of(T, s, nv_, "T");
        const double *friction = F ? rows_of(*F, s, nv_, "F") : nullptr, *step = rows_of(S, 1, s, "S");
        const std::size_t gains = G.ndim() == 2 && G.shape(0) == s && s != 1 ? s : 1;
        const double *gain = rows_of(G, gains, nv_, "G"), *keep = rows_of(K, gains, nv_, "K");
        const std::size_t stride = gains == 1 ? 0 : nv_;
        double * o = const_cast<double *>(rows_of(out, s, nv_, "out"));
        const double *pb = rows_of(p0, 1, nv_, "p0"), *bb = rows_of(b0, 1, nv_, "b0"), *r = rows_of(r0, 1, nv_, "r0");
        double *pe = const_cast<double *>(rows_of(p1, 1, nv_, "p1")), *be = const_cast<double *>(rows_of(b1, 1, nv_, "b1"));
        for (std::size_t k = 0; k < s; ++k, q += nq_, v += nv_, tau += nv_, o += nv_, gain += stride, keep += stride)
        {
          compute(q, v, friction);
          if (friction != nullptr)
            friction += nv_;
          const double dt = step[k];
          for (std::size_t j = 0; j < nv_; ++j)
          {
            const double residual = (p_[j] - pb[j]) / dt - tau[j] - 0.5 * (bb[j] + beta_[j]);
            o[j] = keep[j] * r[j] + gain[j] * residual;
          }
          // this step's p and beta are the next one's p_{k-1} and beta_{k-1}: kept in p1 and b1
          for (std::size_t j = 0; j < nv_; ++j)
          {
            pe[j] = p_[j];
            be[j] = beta_[j];
          }
          pb = pe;
          bb = be;
          r = o;
        }
      }

    private:
      void compute(const double * q, const double * v, const double * f) { terms_.compute(q, v, f); }

      void copy(const Vector & from, Array & to, const char * name) const
      {
        double * d = const_cast<double *>(rows_of(to, 1, nv_, name));
        for (std::size_t j = 0; j < nv_; ++j)
          d[j] = from[static_cast<Eigen::Index>(j)];
      }

      nb::object model_object_, data_object_; // keep the pin.Model and pin.Data alive
      Model & model_;
      Data & data_;
      std::size_t nq_, nv_;
      MomentumTerms terms_;
      const Vector &p_, &beta_; // terms_'s
    };
  } // namespace

  void add_momentum(nb::module_ & m)
  {
    nb::class_<Momentum>(m, "Momentum", "The momentum observer's terms and steps on a pin.Model and its pin.Data.")
      .def(
        nb::init<nb::handle, nb::handle>(), nb::arg("model"), nb::arg("data"),
        "Bind the model and a pin.Data of it the steps write into (both kept alive).")
      .def(
        "terms", &Momentum::terms, nb::arg("q"), nb::arg("v"), nb::arg("f").none(), nb::arg("p").noconvert(),
        nb::arg("b").noconvert(), "p = D v and beta = C^T v - G - f of one sample into p and b.")
      .def(
        "run", &Momentum::run, nb::arg("p0"), nb::arg("b0"), nb::arg("r0"), nb::arg("Q"), nb::arg("V"),
        nb::arg("F").none(), nb::arg("T"), nb::arg("S"), nb::arg("G"), nb::arg("K"), nb::arg("out").noconvert(),
        nb::arg("p1").noconvert(), nb::arg("b1").noconvert(),
        "The filter's steps into out (a row per step) from p0, b0, r0; the last p and beta into p1 and b1.");
  }
} // namespace nldob_kernels
