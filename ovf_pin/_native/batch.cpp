// ovf_pin._native._batch: the Pinocchio and Coal calls of a lock-step OVF step, for a batch
// of slots in one call each (see ovf_pin/_native/__init__.py and planners/_lockstep.py).
//
// Each function loops over the active slots and makes, per slot, exactly the calls the
// Python loop of planners/_lockstep.py makes through Pinocchio's Python bindings, with the
// same argument types as the library's explicit template instantiations (so the very same
// compiled code runs): the results are bit for bit those of the Python calls (tested in
// tests/test_native.py). Only the per-call cost of the bindings goes away.
//
// Arrays come in through the buffer protocol: C-contiguous float64 (int64 for slot and pair
// indices), with their shapes checked here; a wrong array raises ValueError, not a crash.

#include <pinocchio/multibody.hpp>
#include <pinocchio/geometry.hpp>
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/collision/distance.hpp>

#include <boost/python.hpp>

#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

namespace bp = boost::python;
using Model = pinocchio::Model;
using Data = pinocchio::Data;
using GeometryModel = pinocchio::GeometryModel;
using GeometryData = pinocchio::GeometryData;
using Vec = Eigen::VectorXd;
using Mat = Eigen::MatrixXd;
using CRef = Eigen::Ref<const Vec>;

namespace
{

struct BadArray : std::invalid_argument
{
  using std::invalid_argument::invalid_argument;
};

// A C-contiguous buffer of float64 or int64 with a checked shape, released on scope exit.
class Array
{
public:
  Array(const bp::object & obj, const char * name, std::vector<Py_ssize_t> shape, bool integer)
  {
    if (PyObject_GetBuffer(obj.ptr(), &view_, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | PyBUF_WRITABLE)
        != 0)
    {
      PyErr_Clear();
      throw BadArray(std::string(name) + ": expected a writable C-contiguous numpy array");
    }
    held_ = true;
    const std::string fmt = view_.format ? view_.format : "B";
    const bool ok_type = integer ? (view_.itemsize == 8 && (fmt == "l" || fmt == "q"))
                                 : (view_.itemsize == 8 && fmt == "d");
    if (!ok_type)
      throw BadArray(
        std::string(name) + (integer ? ": expected int64" : ": expected float64") + ", got '"
        + fmt + "'");
    if (view_.ndim != static_cast<int>(shape.size()))
      throw BadArray(
        std::string(name) + ": expected " + std::to_string(shape.size()) + " dimensions, got "
        + std::to_string(view_.ndim));
    for (std::size_t k = 0; k < shape.size(); ++k)
      if (shape[k] >= 0 && view_.shape[k] != shape[k])
        throw BadArray(
          std::string(name) + ": dimension " + std::to_string(k) + " is "
          + std::to_string(view_.shape[k]) + ", expected " + std::to_string(shape[k]));
  }
  ~Array()
  {
    if (held_)
      PyBuffer_Release(&view_);
  }
  Array(const Array &) = delete;
  Array & operator=(const Array &) = delete;

  double * d() const { return static_cast<double *>(view_.buf); }
  std::int64_t * i() const { return static_cast<std::int64_t *>(view_.buf); }
  Py_ssize_t dim(int k) const { return view_.shape[k]; }

private:
  Py_buffer view_{};
  bool held_ = false;
};

template<typename T>
std::vector<T *> pointers(const bp::object & seq, const char * what)
{
  std::vector<T *> out;
  const long n = bp::len(seq);
  for (long k = 0; k < n; ++k)
  {
    bp::extract<T &> e(seq[k]);
    if (!e.check())
      throw BadArray(std::string(what) + "[" + std::to_string(k) + "] has the wrong type");
    out.push_back(&e());
  }
  return out;
}

// body(); return 0, or 1 with the exception's message in error (for callers by address,
// which cannot take a C++ exception).
template<typename F>
int run_guarded(std::string & error, F && body) noexcept
{
  try
  {
    body();
    return 0;
  }
  catch (const std::exception & e)
  {
    error = e.what();
  }
  catch (...)
  {
    error = "unknown C++ exception";
  }
  return 1;
}

bp::object item(const bp::dict & d, const char * key)
{
  if (!d.has_key(key))
    throw BadArray(std::string("bind: missing array '") + key + "'");
  return d[key];
}

std::vector<std::size_t> indices(const bp::object & seq)
{
  std::vector<std::size_t> out;
  const long n = bp::len(seq);
  for (long k = 0; k < n; ++k)
    out.push_back(bp::extract<std::size_t>(seq[k]));
  return out;
}

} // namespace

class Batch
{
public:
  // model, gmodel: the planner's Pinocchio Model and GeometryModel.
  // data, gdata: one Data (Jacobians, CRBA; its placements also place the geometry for the
  //   distances) and one GeometryData per slot; rk_data: the Data the RK4 stages use for aba.
  // flat: the distance-pair indices of the obstacle pairs, in the planner's order;
  // other: those of the other pairs (self-collision, satellite), checked for contact.
  // ee_joint, ee_local: the end effector's joint and its point in that joint's frame [m].
  // joint_ids: joints whose origins are the link segments' ends (empty: not needed).
  Batch(
    bp::object model,
    bp::object data,
    bp::object gmodel,
    bp::object gdata,
    bp::object rk_data,
    bp::object flat,
    bp::object other,
    std::size_t ee_joint,
    bp::object ee_local,
    bp::object joint_ids,
    int dim)
  : keep_(bp::make_tuple(model, data, gmodel, gdata, rk_data))
  , model_(&bp::extract<Model &>(model)())
  , gmodel_(&bp::extract<GeometryModel &>(gmodel)())
  , rk_(&bp::extract<Data &>(rk_data)())
  , data_(pointers<Data>(data, "data"))
  , gdata_(pointers<GeometryData>(gdata, "gdata"))
  , flat_(indices(flat))
  , other_(indices(other))
  , ee_joint_(ee_joint)
  , joint_ids_(indices(joint_ids))
  , dim_(dim)
  , nq_(model_->nq)
  , nv_(model_->nv)
  , q_(model_->nq)
  , v_(model_->nv)
  , tau_(model_->nv)
  , out_(model_->nq)
  , jr_(model_->nv, model_->nv)
  {
    if (data_.size() != gdata_.size())
      throw BadArray("data and gdata must have one entry per slot");
    if (dim != 2 && dim != 3)
      throw BadArray("dim must be 2 or 3");
    Array p(ee_local, "ee_local", {3}, false);
    ee_local_ = Eigen::Vector3d(p.d()[0], p.d()[1], p.d()[2]);
    for (std::size_t k : flat_)
      check_pair(k);
    for (std::size_t k : other_)
      check_pair(k);
    if (ee_joint_ >= static_cast<std::size_t>(model_->njoints))
      throw BadArray("ee_joint is not a joint of the model");
    for (std::size_t j : joint_ids_)
      if (j >= static_cast<std::size_t>(model_->njoints))
        throw BadArray("joint_ids holds a joint the model does not have");
  }

  std::size_t slots() const { return data_.size(); }

  // Bind the lock-step buffers once (arrays live as long as the Batch: references are kept),
  // for the phase functions below that compiled code calls by address (no Python per call).
  void bind(bp::dict arrays)
  {
    const Py_ssize_t S = static_cast<Py_ssize_t>(slots());
    const Py_ssize_t F = static_cast<Py_ssize_t>(flat_.size());
    const Py_ssize_t n_ends = static_cast<Py_ssize_t>(joint_ids_.size()) + 1;
    is_bound_ = false;  // until every array has been checked
    bp::dict held(arrays.copy());  // our own references: the arrays (and buffers) stay alive
    bound_ = held;
    auto f = [&](const char * name, std::vector<Py_ssize_t> shape) {
      Array a(item(held, name), name, shape, false);
      return a.d();
    };
    b_q = f("q", {S, nq_});
    b_v = f("v", {S, nv_});
    b_tau = f("tau", {S, nv_});
    b_mass = f("mass", {S, nv_, nv_});
    b_jfull = f("jfull", {S, 6, nv_});
    b_ee = f("ee", {S, dim_});
    b_ends = f("ends", {S, -1, dim_});
    b_dist = f("dist_all", {S, F});
    b_p1 = f("p1_all", {S, F, 3});
    b_p2 = f("p2_all", {S, F, 3});
    {
      Array c(item(held, "contact"), "contact", {S}, true);
      b_contact = c.i();
    }
    for (int k = 0; k < 4; ++k)
      b_a[k] = f(("a" + std::to_string(k)).c_str(), {S, nv_});
    b_o = f("o", {S, nv_});
    b_vs = f("vs", {S, nv_});
    b_qs = f("qs", {S, nq_});
    b_jr = f("jr", {S, nv_, nv_});
    b_dq = f("dq", {S, nv_});
    b_q_next = f("q_next", {S, nq_});
    b_pg = centre_joint_.empty() ? nullptr : f("pg_all", {S, F, 3});
    b_rot = held.has_key("ee_rot") ? f("ee_rot", {S, 3, 3}) : nullptr;
    {
      Py_buffer bv{};
      if (PyObject_GetBuffer(item(held, "bad").ptr(), &bv, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) != 0)
      {
        PyErr_Clear();
        throw BadArray("bad: expected a C-contiguous bool array");
      }
      const bool ok = bv.itemsize == 1 && bv.ndim == 1 && bv.shape[0] == S && bv.format
                      && std::string(bv.format) == "?";
      b_bad = static_cast<const bool *>(bv.buf);
      PyBuffer_Release(&bv);
      if (!ok)
        throw BadArray("bad: expected a bool array of one entry per slot");
    }
    if (!joint_ids_.empty())
    {
      Array e(item(held, "ends"), "ends", {S, n_ends, dim_}, false);
    }
    is_bound_ = true;
  }

  std::uintptr_t address() const { return reinterpret_cast<std::uintptr_t>(this); }

  // For APF: per obstacle pair, the joint and the local point (its frame) of the arm object's
  // centre P_G; frames then also writes the bound "pg_all" (slots, F, 3) [m], world frame.
  void set_centres(bp::object joints, bp::object centres)
  {
    const Py_ssize_t F = static_cast<Py_ssize_t>(flat_.size());
    centre_joint_ = indices(joints);
    if (static_cast<Py_ssize_t>(centre_joint_.size()) != F)
      throw BadArray("set_centres: one joint per obstacle pair");
    for (std::size_t j : centre_joint_)
      if (j >= static_cast<std::size_t>(model_->njoints))
        throw BadArray("set_centres: a joint the model does not have");
    Array c(centres, "centres", {F, 3}, false);
    centre_local_.assign(c.d(), c.d() + 3 * F);
  }

  // The phases from Python (tests, the lock-step loop when numba does not drive it).
  void py_frames(bp::object act) { run(act, [&](auto p, auto n) { return phase_frames(p, n); }); }
  void py_aba(bp::object act) { run(act, [&](auto p, auto n) { return phase_aba(p, n); }); }
  void py_stage(bp::object act, std::int64_t st)
  {
    run(act, [&](auto p, auto n) { return phase_stage(p, n, st); });
  }
  void py_integrate(bp::object act)
  {
    run(act, [&](auto p, auto n) { return phase_integrate(p, n); });
  }
  std::string last_error() const { return error_; }

  // The phases, on the bound arrays, for the slots act[0..n): return 0, or 1 with last_error.
  int phase_frames(const std::int64_t * act, std::int64_t n) noexcept
  {
    return guarded([&] {
      const std::size_t F = flat_.size();
      const Py_ssize_t n_ends = static_cast<Py_ssize_t>(joint_ids_.size()) + 1;
      for (std::int64_t k = 0; k < n; ++k)
      {
        const std::int64_t s = act[k];
        Data & data = *data_[s];
        q_ = Eigen::Map<const Vec>(b_q + s * nq_, nq_);
        pinocchio::computeJointJacobians(*model_, data, CRef(q_));
        data.M.fill(0.0);
        pinocchio::crba(*model_, data, CRef(q_), pinocchio::Convention::LOCAL);
        data.M.triangularView<Eigen::StrictlyLower>() =
          data.M.transpose().triangularView<Eigen::StrictlyLower>();
        Eigen::Map<Eigen::Matrix<double, -1, -1, Eigen::RowMajor>>(b_mass + s * nv_ * nv_, nv_, nv_) =
          data.M;
        Eigen::Map<Eigen::Matrix<double, 6, -1, Eigen::RowMajor>>(b_jfull + s * 6 * nv_, 6, nv_) =
          data.J;
        const Eigen::Vector3d p = data.oMi[ee_joint_].act(ee_local_);
        double * e = b_ee + s * dim_;
        for (int r = 0; r < dim_; ++r)
          e[r] = p[r];
        if (b_rot != nullptr)  // the end effector's joint rotation, row-major (pose targets)
          Eigen::Map<Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(b_rot + s * 9) =
            data.oMi[ee_joint_].rotation();
        if (!joint_ids_.empty())
        {
          double * row = b_ends + s * n_ends * dim_;
          for (std::size_t k2 = 0; k2 < joint_ids_.size(); ++k2)
            for (int r = 0; r < dim_; ++r)
              row[k2 * dim_ + r] = data.oMi[joint_ids_[k2]].translation()[r];
          for (int r = 0; r < dim_; ++r)
            row[(n_ends - 1) * dim_ + r] = e[r];
        }
        if (b_pg != nullptr)
          for (std::size_t f = 0; f < F; ++f)
          {
            const Eigen::Vector3d local(
              centre_local_[3 * f], centre_local_[3 * f + 1], centre_local_[3 * f + 2]);
            const Eigen::Vector3d c = data.oMi[centre_joint_[f]].act(local);
            for (int r = 0; r < 3; ++r)
              b_pg[(s * F + f) * 3 + r] = c[r];
          }
        GeometryData & gdata = *gdata_[s];
        // computeDistances(model, cdata, gmodel, gdata, q) without its forward kinematics:
        // the joint placements of computeJointJacobians above are the same numbers.
        pinocchio::updateGeometryPlacements(*model_, data, *gmodel_, gdata);
        pinocchio::computeDistances(*gmodel_, gdata);
        for (std::size_t f = 0; f < F; ++f)
        {
          const auto & res = gdata.distanceResults[flat_[f]];
          b_dist[s * F + f] = res.min_distance;
          for (int r = 0; r < 3; ++r)
          {
            b_p1[(s * F + f) * 3 + r] = res.nearest_points[0][r];
            b_p2[(s * F + f) * 3 + r] = res.nearest_points[1][r];
          }
        }
        std::int64_t hit = -1;
        for (std::size_t c = 0; c < other_.size(); ++c)
          if (gdata.distanceResults[other_[c]].min_distance <= 0.0)
          {
            hit = static_cast<std::int64_t>(c);
            break;
          }
        b_contact[s] = hit;
      }
    });
  }

  // a0 = aba(q, v, tau).
  int phase_aba(const std::int64_t * act, std::int64_t n) noexcept
  {
    return guarded([&] {
      for (std::int64_t k = 0; k < n; ++k)
      {
        const std::int64_t s = act[k];
        one_aba(b_q + s * nq_, b_v + s * nv_, b_tau + s * nv_, b_a[0] + s * nv_);
      }
    });
  }

  // Stage st (1..3): qs = integrate(q, o); a_st = aba(qs, vs, tau); jr = dIntegrate(q, o, ARG1).
  int phase_stage(const std::int64_t * act, std::int64_t n, std::int64_t st) noexcept
  {
    return guarded([&] {
      if (st < 1 || st > 3)
        throw BadArray("stage must be 1, 2 or 3");
      for (std::int64_t k = 0; k < n; ++k)
      {
        const std::int64_t s = act[k];
        one_integrate(b_q + s * nq_, b_o + s * nv_, b_qs + s * nq_);
        one_aba(b_qs + s * nq_, b_vs + s * nv_, b_tau + s * nv_, b_a[st] + s * nv_);
        q_ = Eigen::Map<const Vec>(b_q + s * nq_, nq_);
        v_ = Eigen::Map<const Vec>(b_o + s * nv_, nv_);
        jr_.setZero();
        pinocchio::dIntegrate(*model_, q_, v_, jr_, pinocchio::ARG1);
        Eigen::Map<Eigen::Matrix<double, -1, -1, Eigen::RowMajor>>(b_jr + s * nv_ * nv_, nv_, nv_) =
          jr_;
      }
    });
  }

  // q_next = q if bad else integrate(q, dq).
  int phase_integrate(const std::int64_t * act, std::int64_t n) noexcept
  {
    return guarded([&] {
      for (std::int64_t k = 0; k < n; ++k)
      {
        const std::int64_t s = act[k];
        if (b_bad[s])
          std::copy(b_q + s * nq_, b_q + (s + 1) * nq_, b_q_next + s * nq_);
        else
          one_integrate(b_q + s * nq_, b_dq + s * nv_, b_q_next + s * nq_);
      }
    });
  }

private:
  template<typename F>
  void run(const bp::object & act_o, F && phase)
  {
    Array act(act_o, "act", {-1}, true);
    const Py_ssize_t S = static_cast<Py_ssize_t>(slots());
    for (Py_ssize_t k = 0; k < act.dim(0); ++k)
      if (act.i()[k] < 0 || act.i()[k] >= S)
        throw BadArray("act holds a slot out of range");
    if (phase(act.i(), static_cast<std::int64_t>(act.dim(0))) != 0)
      throw std::runtime_error(error_);
  }

  template<typename F>
  int guarded(F && body) noexcept
  {
    if (!is_bound_)
    {
      error_ = "the batch's arrays are not bound (call bind first)";
      return 1;
    }
    return run_guarded(error_, body);
  }

  void check_pair(std::size_t k) const
  {
    if (k >= gmodel_->collisionPairs.size())
      throw BadArray("a pair index is not a collision pair of the geometry model");
  }

  void one_aba(const double * q, const double * v, const double * tau, double * out)
  {
    q_ = Eigen::Map<const Vec>(q, nq_);
    v_ = Eigen::Map<const Vec>(v, nv_);
    tau_ = Eigen::Map<const Vec>(tau, nv_);
    const Vec & a =
      pinocchio::aba(*model_, *rk_, CRef(q_), CRef(v_), CRef(tau_), pinocchio::Convention::LOCAL);
    Eigen::Map<Vec>(out, nv_) = a;
  }

  void one_integrate(const double * q, const double * dv, double * out)
  {
    q_ = Eigen::Map<const Vec>(q, nq_);
    v_ = Eigen::Map<const Vec>(dv, nv_);
    pinocchio::integrate(*model_, q_, v_, out_);
    Eigen::Map<Vec>(out, nq_) = out_;
  }

  bp::tuple keep_;  // the Python objects the pointers below live in
  Model * model_;
  GeometryModel * gmodel_;
  Data * rk_;
  std::vector<Data *> data_;
  std::vector<GeometryData *> gdata_;
  std::vector<std::size_t> flat_, other_;
  std::size_t ee_joint_;
  Eigen::Vector3d ee_local_;
  std::vector<std::size_t> joint_ids_;
  int dim_;
  Py_ssize_t nq_, nv_;
  Vec q_, v_, tau_, out_;
  Mat jr_;
  // Bound arrays (see bind): raw views of the numpy buffers held in bound_.
  bp::object bound_;
  bool is_bound_ = false;
  std::string error_;
  double *b_q = nullptr, *b_v = nullptr, *b_tau = nullptr, *b_mass = nullptr,
         *b_jfull = nullptr, *b_ee = nullptr, *b_ends = nullptr, *b_dist = nullptr,
         *b_p1 = nullptr, *b_p2 = nullptr, *b_o = nullptr, *b_vs = nullptr, *b_qs = nullptr,
         *b_jr = nullptr, *b_dq = nullptr, *b_q_next = nullptr;
  double * b_a[4] = {nullptr, nullptr, nullptr, nullptr};
  double * b_pg = nullptr;
  double * b_rot = nullptr;
  std::vector<std::size_t> centre_joint_;
  std::vector<double> centre_local_;
  std::int64_t * b_contact = nullptr;
  const bool * b_bad = nullptr;
};


// The Pinocchio and Coal calls of one RRT sub-step (planners/rrt/edges.py, _EdgeKernel.substep),
// for the compiled edge growth of planners/_rrt_kernel.py, which calls them by address:
// per sub-step crba at two joint vectors, integrate, and computeDistances with its forward
// kinematics (clearance; or witness, the distances and placements of the motion certificate
// of geometry/_certificate_kernel.py). They are the calls (and argument types) of the Python
// bindings that _EdgeKernel makes, so the results are the same bit for bit
// (tests/test_native.py).
class RrtCalls
{
public:
  // model, gmodel: the planner's Model and GeometryModel; crba_data: the Data of the CRBA
  // calls; fk_data, gdata: the Data and GeometryData of the distance pass (every pair).
  RrtCalls(bp::object model, bp::object crba_data, bp::object fk_data, bp::object gmodel,
           bp::object gdata)
  : keep_(bp::make_tuple(model, crba_data, fk_data, gmodel, gdata))
  , model_(&bp::extract<Model &>(model)())
  , crba_(&bp::extract<Data &>(crba_data)())
  , fk_(&bp::extract<Data &>(fk_data)())
  , gmodel_(&bp::extract<GeometryModel &>(gmodel)())
  , gdata_(&bp::extract<GeometryData &>(gdata)())
  , nq_(model_->nq)
  , nv_(model_->nv)
  , nbq_(model_->njoints > 1 ? model_->joints[1].nq() : 0)
  , scratch_(pinocchio::neutral(*model_))
  , q_(model_->nq)
  , v_(model_->nv)
  , out_(model_->nq)
  {
    if (model_->njoints < 2)
      throw BadArray("the model has no base joint");
    if (nq_ - nbq_ != nv_ - model_->joints[1].nv())
      throw BadArray("the arm joints must have as many coordinates as velocities");
  }

  std::uintptr_t address() const { return reinterpret_cast<std::uintptr_t>(this); }
  std::string last_error() const { return error_; }

  // mass (nv, nv), row-major = crba(model, crba_data, q) with q the neutral base pose and the
  // arm joints (nv - nb,) given, symmetrised as the bindings return it.
  int crba(const double * joints, double * mass) noexcept
  {
    return guarded([&] {
      for (Py_ssize_t k = nbq_; k < nq_; ++k)
        scratch_[k] = joints[k - nbq_];
      crba_->M.fill(0.0);
      pinocchio::crba(*model_, *crba_, CRef(scratch_), pinocchio::Convention::LOCAL);
      crba_->M.triangularView<Eigen::StrictlyLower>() =
        crba_->M.transpose().triangularView<Eigen::StrictlyLower>();
      Eigen::Map<Eigen::Matrix<double, -1, -1, Eigen::RowMajor>>(mass, nv_, nv_) = crba_->M;
    });
  }

  // out (nq,) = integrate(model, q, v).
  int integrate(const double * q, const double * v, double * out) noexcept
  {
    return guarded([&] {
      q_ = Eigen::Map<const Vec>(q, nq_);
      v_ = Eigen::Map<const Vec>(v, nv_);
      pinocchio::integrate(*model_, q_, v_, out_);
      Eigen::Map<Vec>(out, nq_) = out_;
    });
  }

  // out[0] = the smallest min_distance of every pair after computeDistances(model, fk_data,
  // gmodel, gdata, q) [m] (inf without pairs).
  int clearance(const double * q, double * out) noexcept
  {
    return guarded([&] {
      q_ = Eigen::Map<const Vec>(q, nq_);
      pinocchio::computeDistances(*model_, *fk_, *gmodel_, *gdata_, CRef(q_));
      double best = std::numeric_limits<double>::infinity();
      for (const auto & res : gdata_->distanceResults)
        if (res.min_distance < best)
          best = res.min_distance;
      out[0] = best;
    });
  }

  // The joints witness() reads after its distance pass: blocks, those whose placements it
  // writes (the certificate's bodies); points, those whose origins are the link end points;
  // ee_joint and ee_local [m], the end effector's joint and its point in that joint's frame.
  void set_witness(bp::object blocks, bp::object points, std::size_t ee_joint,
                   bp::object ee_local)
  {
    std::vector<std::size_t> b = indices(blocks), p = indices(points);
    for (std::size_t j : b)
      check_joint(j);
    for (std::size_t j : p)
      check_joint(j);
    check_joint(ee_joint);
    Array local(ee_local, "ee_local", {3}, false);
    block_joints_ = b;
    point_joints_ = p;
    ee_joint_ = ee_joint;
    ee_local_ = Eigen::Map<const Eigen::Vector3d>(local.d());
  }

  // After computeDistances(model, fk_data, gmodel, gdata, q): out = [min_distance of each
  // pair (n_pairs), oMi.toHomogeneousMatrix() row-major of each block joint (16 each), the
  // translations of the point joints and oMi[ee_joint].act(ee_local) (3 each)] [m].
  int witness(const double * q, double * out) noexcept
  {
    return guarded([&] {
      q_ = Eigen::Map<const Vec>(q, nq_);
      pinocchio::computeDistances(*model_, *fk_, *gmodel_, *gdata_, CRef(q_));
      double * o = out;
      for (const auto & res : gdata_->distanceResults)
        *o++ = res.min_distance;
      for (std::size_t j : block_joints_)
      {
        Eigen::Map<Eigen::Matrix<double, 4, 4, Eigen::RowMajor>> placement(o);
        placement = fk_->oMi[j].toHomogeneousMatrix();
        o += 16;
      }
      for (std::size_t j : point_joints_)
      {
        Eigen::Map<Eigen::Vector3d> origin(o);
        origin = fk_->oMi[j].translation();
        o += 3;
      }
      Eigen::Map<Eigen::Vector3d> ee(o);
      ee = fk_->oMi[ee_joint_].act(ee_local_);
    });
  }

private:
  template<typename F>
  int guarded(F && body) noexcept
  {
    return run_guarded(error_, body);
  }

  void check_joint(std::size_t j) const
  {
    if (j >= static_cast<std::size_t>(model_->njoints))
      throw BadArray("set_witness: a joint index is not a joint of the model");
  }

  bp::tuple keep_;  // the Python objects the pointers below live in
  Model * model_;
  Data * crba_;
  Data * fk_;
  GeometryModel * gmodel_;
  GeometryData * gdata_;
  Py_ssize_t nq_, nv_, nbq_;
  Vec scratch_, q_, v_, out_;
  std::vector<std::size_t> block_joints_, point_joints_;
  std::size_t ee_joint_ = 0;
  Eigen::Vector3d ee_local_ = Eigen::Vector3d::Zero();
  std::string error_;
};

// The phases by address, for compiled callers (planners/_lockstep.py, _advance): each takes
// the Batch (its address), the active slots act[0..n) and, for stages, the stage number.
extern "C"
{
  int ovf_phase_frames(void * batch, const std::int64_t * act, std::int64_t n, std::int64_t)
  {
    return static_cast<Batch *>(batch)->phase_frames(act, n);
  }
  int ovf_phase_aba(void * batch, const std::int64_t * act, std::int64_t n, std::int64_t)
  {
    return static_cast<Batch *>(batch)->phase_aba(act, n);
  }
  int ovf_phase_stage(void * batch, const std::int64_t * act, std::int64_t n, std::int64_t st)
  {
    return static_cast<Batch *>(batch)->phase_stage(act, n, st);
  }
  int ovf_phase_integrate(void * batch, const std::int64_t * act, std::int64_t n, std::int64_t)
  {
    return static_cast<Batch *>(batch)->phase_integrate(act, n);
  }
  // The RRT sub-step calls by address: f(calls, a, b, out) on float64 buffers (see RrtCalls).
  int ovf_rrt_crba(void * calls, const double * joints, const double *, double * mass)
  {
    return static_cast<RrtCalls *>(calls)->crba(joints, mass);
  }
  int ovf_rrt_integrate(void * calls, const double * q, const double * v, double * out)
  {
    return static_cast<RrtCalls *>(calls)->integrate(q, v, out);
  }
  int ovf_rrt_clearance(void * calls, const double * q, const double *, double * out)
  {
    return static_cast<RrtCalls *>(calls)->clearance(q, out);
  }
  int ovf_rrt_witness(void * calls, const double * q, const double *, double * out)
  {
    return static_cast<RrtCalls *>(calls)->witness(q, out);
  }
}

// Append geometry objects to a GeometryModel in one step: the model is the one that calling
// addGeometryObject(object) on each, in order, would give. That call grows the
// ngeoms x ngeoms collisionPairMapping by one row and column per object, copying it each
// time (cubic in the object count: 3 000 obstacles took 20 s); here it is resized once and
// the new rows and columns set to -1 (no pair), as addGeometryObject sets them.
static void append_geometry_objects(bp::object gmodel, bp::list objects)
{
  GeometryModel & g = bp::extract<GeometryModel &>(gmodel)();
  const long k = bp::len(objects);
  std::vector<pinocchio::GeometryObject> add;
  add.reserve(static_cast<std::size_t>(k));
  for (long i = 0; i < k; ++i)
    add.push_back(bp::extract<const pinocchio::GeometryObject &>(objects[i])());
  const Eigen::Index old = static_cast<Eigen::Index>(g.ngeoms);
  g.geometryObjects.insert(g.geometryObjects.end(), add.begin(), add.end());
  g.ngeoms += static_cast<pinocchio::Index>(k);
  const Eigen::Index n = static_cast<Eigen::Index>(g.ngeoms);
  g.collisionPairMapping.conservativeResize(n, n);
  g.collisionPairMapping.rightCols(n - old).fill(-1);
  g.collisionPairMapping.bottomRows(n - old).fill(-1);
}

static void translate(const BadArray & e)
{
  PyErr_SetString(PyExc_ValueError, e.what());
}

BOOST_PYTHON_MODULE(_batch)
{
  bp::import("pinocchio");
  bp::register_exception_translator<BadArray>(&translate);
  bp::class_<Batch, boost::noncopyable>(
    "Batch",
    "The Pinocchio and Coal calls of a lock-step OVF step over a batch of slots.",
    bp::init<
      bp::object, bp::object, bp::object, bp::object, bp::object, bp::object, bp::object,
      std::size_t, bp::object, bp::object, int>())
    .add_property("slots", &Batch::slots)
    .def("bind", &Batch::bind)
    .def("set_centres", &Batch::set_centres)
    .def("frames", &Batch::py_frames)
    .def("aba", &Batch::py_aba)
    .def("stage", &Batch::py_stage)
    .def("integrate", &Batch::py_integrate)
    .add_property("address", &Batch::address)
    .add_property("last_error", &Batch::last_error);
  bp::class_<RrtCalls, boost::noncopyable>(
    "RrtCalls",
    "The Pinocchio and Coal calls of an RRT sub-step, by address for compiled callers.",
    bp::init<bp::object, bp::object, bp::object, bp::object, bp::object>())
    .def("set_witness", &RrtCalls::set_witness,
         (bp::arg("blocks"), bp::arg("points"), bp::arg("ee_joint"), bp::arg("ee_local")))
    .add_property("address", &RrtCalls::address)
    .add_property("last_error", &RrtCalls::last_error);
  bp::def(
    "append_geometry_objects", &append_geometry_objects, (bp::arg("gmodel"), bp::arg("objects")),
    "Add the objects to the GeometryModel in order, as addGeometryObject would, in one step.");
}
