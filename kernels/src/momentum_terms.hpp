// The momentum observer's terms p = D(q) v and beta = C^T(q, v) v - G(q) - F in one O(n) pass: shared by
// momentum.cpp (the momentum observer) and kalman.cpp (the Kalman observer, whose measurement is p).
//
// With the world-frame spatial velocity v_i of body i, its world-frame inertia I_i, the world-frame motion
// subspace S_j of joint j (the columns of data.J) and the subtree momentum H_j = sum_{i in sub(j)} I_i v_i,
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
// (tests/test_kernels_momentum.py bounds them). The workspace is allocated once, with the object.
#pragma once
#include "common.hpp"

#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/spatial/force.hpp>
#include <pinocchio/spatial/inertia.hpp>
#include <pinocchio/spatial/motion.hpp>

#include <string>
#include <vector>

namespace nldob_kernels
{
  // A pin.Model and a pin.Data of it handed over from Python: kept alive, read as the C++ objects (the base of
  // the family's kernel classes).
  struct Handed
  {
    Handed(nb::handle model_object, nb::handle data_object)
    : model_object(nb::borrow(model_object))
    , data_object(nb::borrow(data_object))
    , model(extract<Model>(model_object, "Model"))
    , data(extract<Data>(data_object, "Data"))
    , nq(static_cast<std::size_t>(model.nq))
    , nv(static_cast<std::size_t>(model.nv))
    {
    }

    nb::object model_object, data_object;
    Model & model;
    Data & data;
    std::size_t nq, nv;
  };

  class MomentumTerms
  {
  public:
    using Motion = pinocchio::Motion;
    using Force = pinocchio::Force;

    // Terms of `model`, computed in `data` (a pin.Data of it). A mimic joint's motion is its primary's (no
    // columns of its own in data.J): the recursion does not model it, and `what` names the kernel that refuses it.
    MomentumTerms(Model & model, Data & data, const char * what)
    : model_(model)
    , data_(data)
    , nq_(static_cast<std::size_t>(model.nq))
    , nv_(static_cast<std::size_t>(model.nv))
    , velocity_(static_cast<std::size_t>(model.njoints))
    , momentum_(static_cast<std::size_t>(model.njoints))
    , weight_(static_cast<std::size_t>(model.njoints))
    , p(model.nv)
    , beta(model.nv)
    {
      for (std::size_t i = 1; i < static_cast<std::size_t>(model_.njoints); ++i)
        if (model_.joints[i].shortname().find("Mimic") != std::string::npos)
          throw nb::value_error(
            (std::string("the compiled ") + what + " kernel does not take mimic joints: joint " + model_.names[i]
             + " is one")
              .c_str());
    }

    // p and beta at (q, v), minus the friction f if given (the comment at the top).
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
          p[j] = axis.dot(h) + model.armature[a + c] * v[j];
          beta[j] = velocity_[i].cross(axis).dot(h) - axis.dot(g);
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
          beta[j] -= f[j];
    }

  private:
    Model & model_;
    Data & data_;
    std::size_t nq_, nv_;
    PINOCCHIO_ALIGNED_STD_VECTOR(Motion) velocity_;
    PINOCCHIO_ALIGNED_STD_VECTOR(Force) momentum_;
    PINOCCHIO_ALIGNED_STD_VECTOR(Force) weight_;

  public:
    Vector p, beta; // the terms of the last compute()
  };
} // namespace nldob_kernels
