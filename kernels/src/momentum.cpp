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
#include "stepper.hpp"

#include <limits>

namespace nldob_kernels
{
  namespace
  {
    class Momentum : public Handed
    {
    public:
      Momentum(nb::handle model_object, nb::handle data_object)
      : Handed(model_object, data_object)
      , terms_(model, data, "momentum")
      , p_(terms_.p)
      , beta_(terms_.beta)
      {
      }

      // p and beta = C^T v - G - F of one sample into p and b (F: friction, or none).
      void terms(ConstArray q, ConstArray v, std::optional<ConstArray> f, Array p, Array b)
      {
        const double * friction = f ? rows_of(*f, 1, nv, "f") : nullptr;
        compute(rows_of(q, 1, nq, "q"), rows_of(v, 1, nv, "v"), friction);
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
        const double *q = rows_of(Q, s, nq, "Q"), *v = rows_of(V, s, nv, "V"), *tau = rows_of(T, s, nv, "T");
        const double *friction = F ? rows_of(*F, s, nv, "F") : nullptr, *step = rows_of(S, 1, s, "S");
        const std::size_t gains = G.ndim() == 2 && G.shape(0) == s && s != 1 ? s : 1;
        const double *gain = rows_of(G, gains, nv, "G"), *keep = rows_of(K, gains, nv, "K");
        const std::size_t stride = gains == 1 ? 0 : nv;
        double * o = const_cast<double *>(rows_of(out, s, nv, "out"));
        const double *pb = rows_of(p0, 1, nv, "p0"), *bb = rows_of(b0, 1, nv, "b0"), *r = rows_of(r0, 1, nv, "r0");
        double *pe = const_cast<double *>(rows_of(p1, 1, nv, "p1")), *be = const_cast<double *>(rows_of(b1, 1, nv, "b1"));
        for (std::size_t k = 0; k < s; ++k, q += nq, v += nv, tau += nv, o += nv, gain += stride, keep += stride)
        {
          advance(q, v, friction, pb, bb, r, tau, step[k], gain, keep, o);
          if (friction != nullptr)
            friction += nv;
          // this step's p and beta are the next one's p_{k-1} and beta_{k-1}: kept in p1 and b1
          for (std::size_t j = 0; j < nv; ++j)
          {
            pe[j] = p_[j];
            be[j] = beta_[j];
          }
          pb = pe;
          bb = be;
          r = o;
        }
      }

      // One step into o (r_k) from p, beta and r of the sample before (pb, bb, r): this sample's p and beta are
      // then momentum() and balance(). f: the friction at v, or nullptr.
      void advance(
        const double * q,
        const double * v,
        const double * f,
        const double * pb,
        const double * bb,
        const double * r,
        const double * tau,
        double dt,
        const double * gain,
        const double * keep,
        double * o)
      {
        compute(q, v, f);
        for (std::size_t j = 0; j < nv; ++j)
        {
          const double residual = (p_[j] - pb[j]) / dt - tau[j] - 0.5 * (bb[j] + beta_[j]);
          o[j] = keep[j] * r[j] + gain[j] * residual;
        }
      }

      const Vector & momentum() const { return p_; }
      const Vector & balance() const { return beta_; }

      // p_ and beta_ at (q, v), minus the friction f if given (momentum_terms.hpp).
      void compute(const double * q, const double * v, const double * f) { terms_.compute(q, v, f); }

    private:
      void copy(const Vector & from, Array & to, const char * name) const
      {
        double * d = const_cast<double *>(rows_of(to, 1, nv, name));
        for (std::size_t j = 0; j < nv; ++j)
          d[j] = from[static_cast<Eigen::Index>(j)];
      }

      MomentumTerms terms_;
      const Vector &p_, &beta_; // terms_'s
    };

    Momentum & momentum_of(nb::handle kernel)
    {
      if (!nb::isinstance<Momentum>(kernel))
        throw nb::type_error("kernel is not an nldob_kernels.Momentum");
      return *nb::inst_ptr<Momentum>(kernel);
    }

    // The momentum observer's per-sample update in one C++ call (momentum.MomentumObserver on the compiled
    // backend, every discretization): base.py's update -> _update_one -> _take with ResidualObserver._start
    // (sample 0: p and beta, refused if they overflow: check_terms) and MomentumObserver._step's compiled branch
    // (Momentum::advance, the block run's step: the same bits), on the observer's own state (stepper.hpp):
    // here also _momentum, _balance (p and beta of the last sample) and the filter gain cached for a step
    // (_filter_dt, _filter, _keep). A step of another length than the cached one gets its gain from the
    // observer's _filter_for (Python's numbers: math.expm1 for "exact"); for forward Euler ("euler", g = K dt)
    // only when K dt < 2 in every joint, else the call declines and filter_gain raises StabilityError or warns.
    // Besides Stepper's, a call declines an estimate that is not finite (an overflow: NonFiniteError) and
    // sample-0 terms that check_terms refuses, or might: any not finite, or so large (|x| > DBL_MAX / (4 nv))
    // that Python's sum of them could overflow.
    class MomentumStepper : public Stepper
    {
    public:
      MomentumStepper(nb::handle kernel, nb::handle robot, nb::handle unkept, double same_step, bool euler)
      : Stepper(robot, momentum_of(kernel).nq, momentum_of(kernel).nv, same_step)
      , kernel_object_(nb::borrow(kernel))
      , momentum_(momentum_of(kernel))
      , unkept_(nb::borrow(unkept))
      , euler_(euler)
      , f_(static_cast<Eigen::Index>(nv_))
      {
      }

      // The estimate at this sample (a new array, clipped to limit), or None: declined, nothing changed.
      nb::object update(nb::handle observer, nb::handle q, nb::handle v, nb::handle tau, nb::handle dt)
      {
        Sample s;
        const double * f = nullptr;
        if (!intake(observer, q, v, tau, dt, s) || !friction(s.v, f_.data(), f))
          return nb::none();
        nb::object state;
        if (s.previous == Py_None)
        {
          state = initial(s);  // sample 0: the initial estimate, p and beta at it
          if (!state.is_valid())
            return nb::none();
          momentum_.compute(s.q, s.v, f);
          if (!moderate(momentum_.momentum()) || !moderate(momentum_.balance()))
            return nb::none();  // check_terms decides (NonFiniteError)
        }
        else
        {
          const double * r = numbers(item(s.obs, keys_.state), nv_, false);
          const double * p0 = numbers(item(s.obs, keys_.momentum), nv_, false);
          const double * b0 = numbers(item(s.obs, keys_.balance), nv_, false);
          const double *gain = nullptr, *keep = nullptr;
          if (r == nullptr || p0 == nullptr || b0 == nullptr || !filter(observer, s, gain, keep))
            return nb::none();
          Fresh estimate(nv_);
          momentum_.advance(s.q, s.v, f, p0, b0, r, s.tau0, s.step, gain, keep, estimate.data);
          if (!finite(estimate.data, nv_))  // an overflow: the Python path raises NonFiniteError naming the inputs
            return nb::none();
          state = std::move(estimate.object);
        }
        Fresh p(nv_, momentum_.momentum().data()), beta(nv_, momentum_.balance().data());
        return commit(s, state, unkept_, unkept_, [&] {  // _remember: (UNKEPT, UNKEPT, tau)
          set(s.obs, keys_.momentum, p.object.ptr());
          set(s.obs, keys_.balance, beta.object.ptr());
        });
      }

    private:
      // The filter gain g and 1 - g for the sample's step (MomentumObserver._filter_for's cache); false: declined.
      bool filter(nb::handle observer, const Sample & s, const double *& gain, const double *& keep)
      {
        if (float_of(item(s.obs, keys_.filter_dt)) != s.step)  // not the cached step (NaN: none cached)
        {
          if (euler_)  // filter_gain's bound, rows.max() >= 2: past it Python raises or warns
          {
            const double * K = numbers(item(s.obs, keys_.gain_), nv_, false);
            if (K == nullptr)
              return false;
            for (std::size_t j = 0; j < nv_; ++j)
              if (!(K[j] * s.step < 2.0))
                return false;
          }
          observer.attr(keys_.filter_for)(s.step);
          if (float_of(item(s.obs, keys_.filter_dt)) != s.step)
            return false;
        }
        gain = numbers(item(s.obs, keys_.filter), nv_, false);
        keep = numbers(item(s.obs, keys_.keep), nv_, false);
        return gain != nullptr && keep != nullptr;
      }

      // Finite, and small enough that no sum of them in Python floats overflows (check_terms's test).
      bool moderate(const Vector & x) const
      {
        const double bound = std::numeric_limits<double>::max() / (4.0 * static_cast<double>(nv_));
        for (Eigen::Index j = 0; j < x.size(); ++j)
          if (!(std::fabs(x[j]) <= bound))
            return false;
        return true;
      }

      nb::object kernel_object_;  // keeps the Momentum (and its model and data) alive
      Momentum & momentum_;
      nb::object unkept_;  // base.UNKEPT: what _remember keeps of q and v
      bool euler_;
      Vector f_;  // F(v)
    };
  } // namespace

  void add_momentum(nb::module_ & m)
  {
    import_numpy();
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
    nb::class_<MomentumStepper> momentumstepper_class(
      m, "MomentumStepper",
      "The momentum observer's per-sample update in one call, on the observer's own state (momentum.cpp).");
    momentumstepper_class.def(
      nb::init<nb::handle, nb::handle, nb::handle, double, bool>(), nb::arg("kernel"), nb::arg("robot"),
      nb::arg("unkept"), nb::arg("same_step"), nb::arg("euler"),
      "For an observer's Momentum kernel, its robot (no unit blocks), base.UNKEPT, samples.SAME_STEP and "
      "whether its discretization is forward Euler.");
    define_stepper_methods(momentumstepper_class);
  }
} // namespace nldob_kernels
