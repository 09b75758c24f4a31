// The generalized-momentum observer's step (nldob/observers/momentum_steps.py) in C++: its terms in one O(n)
// pass, its residual and its filter.
//
// Terms. With the world-frame spatial velocity v_i of body i, its world-frame inertia I_i, the world-frame
// motion subspace S_j of joint j (the columns of data.J) and the subtree momentum H_j = sum_{i in sub(j)} I_i v_i,
//
//   p_j = (D(q) v)_j = S_j . H_j + armature_j v_j,
//   (C^T(q, v) v)_j = (v_j x S_j) . H_j,
//   G_j = S_j . sum_{i in sub(j)} I_i a_g,        a_g = -gravity,
//
// The first is the RNEA of a gravity-free model at (q, 0, v) (Python: pin.rnea); the second is
// dT/dq_j with T = 1/2 v^T D v, which equals C^T v for the Christoffel-form C of pin.computeCoriolisMatrix
// (D' = C + C^T and C v the Coriolis force give C^T v = D' v - C v, and with S_j' = v_j x S_j and
// D' v - C v = (v_j x S_j) . H_j); the third is pin.computeGeneralizedGravity. One
// pinocchio::computeJointJacobians (libpinocchio_default's instantiation: oMi and J) and two loops over
// the joints give all three: O(n), where computeCoriolisMatrix is O(n^2) and a product with v on top.
// The same math as Python's three calls but other operations: the results differ in the last bits
// (tests/test_kernels_momentum.py bounds them).
//
// Step from sample k-1 to k, elementwise in the order of momentum_steps.residual and filtered:
//   beta_k = (C^T v - G) - F,   d_k = (p_k - p_{k-1}) / dt_k - tau_{k-1} - 0.5 (beta_{k-1} + beta_k),
//   r_k = keep_k r_{k-1} + gain_k d_k.
// The workspace is allocated once per observer (Momentum), nothing per sample.
#include "common.hpp"

#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/spatial/force.hpp>
#include <pinocchio/spatial/inertia.hpp>
#include <pinocchio/spatial/motion.hpp>

#include <vector>

namespace nldob_kernels
{
  namespace
  {
    using Motion = pinocchio::Motion;
    using Force = pinocchio::Force;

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
      , velocity_(static_cast<std::size_t>(model_.njoints))
      , momentum_(static_cast<std::size_t>(model_.njoints))
      , weight_(static_cast<std::size_t>(model_.njoints))
      , p_(model_.nv)
      , beta_(model_.nv)
      {
        // A mimic joint's motion is its primary's (no columns of its own in data.J): the recursion does not model it.
        for (std::size_t i = 1; i < static_cast<std::size_t>(model_.njoints); ++i)
          if (model_.joints[i].shortname().find("Mimic") != std::string::npos)
            throw nb::value_error(
              ("the compiled momentum kernel does not take mimic joints: joint " + model_.names[i] + " is one")
                .c_str());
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
      // p_ and beta_ at (q, v), minus the friction f if given (the module comment).
      void compute(const double * q, const double * v, const double * f)
      {
        const Model & model = model_;
        pinocchio::computeJointJacobians(model, data_, ConstRef(ConstMap(q, static_cast<Eigen::Index>(nq_))));
        const auto & J = data_.J;
        const Motion gravity(-model.gravity);
        const auto joints = static_cast<std::size_t>(model.njoints);
        velocity_[0].setZero();
        for (std::size_t i = 1; i < joints; ++i)
        {
          const auto a = model.idx_vs[i], w = model.nvs[i];
          const auto parent = static_cast<std::size_t>(model.parents[i]);
          Motion & vi = velocity_[i];
          vi = velocity_[parent];
          for (int c = 0; c < w; ++c) // column by column: no dynamic-size product for a joint of one or few DoF
            vi.toVector() += J.col(a + c) * v[a + c];
          const pinocchio::Inertia inertia = data_.oMi[i].act(model.inertias[i]);
          momentum_[i] = inertia * vi;
          weight_[i] = inertia * gravity;
        }
        for (std::size_t i = joints - 1; i > 0; --i)
        {
          const auto a = model.idx_vs[i], w = model.nvs[i];
          const Force &h = momentum_[i], &g = weight_[i];
          for (int c = 0; c < w; ++c)
          {
            const auto j = static_cast<std::size_t>(a + c);
            const Motion axis(J.col(a + c));
            p_[j] = axis.dot(h) + model.armature[a + c] * v[j];
            beta_[j] = velocity_[i].cross(axis).dot(h) - axis.dot(g);
          }
          const auto parent = static_cast<std::size_t>(model.parents[i]);
          if (parent > 0)
          {
            momentum_[parent] += h;
            weight_[parent] += g;
          }
        }
        if (f != nullptr)
          for (std::size_t j = 0; j < nv_; ++j)
            beta_[j] -= f[j];
      }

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
      PINOCCHIO_ALIGNED_STD_VECTOR(Motion) velocity_;
      PINOCCHIO_ALIGNED_STD_VECTOR(Force) momentum_;
      PINOCCHIO_ALIGNED_STD_VECTOR(Force) weight_;
      Vector p_, beta_;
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
