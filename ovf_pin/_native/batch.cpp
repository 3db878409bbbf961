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
  // data, cdata, gdata: one Data (Jacobians, CRBA), one Data (distances) and one GeometryData
  //   per slot; rk_data: the Data the RK4 stages use for aba.
  // flat: the distance-pair indices of the obstacle pairs, in the planner's order;
  // other: those of the other pairs (self-collision, satellite), checked for contact.
  // ee_joint, ee_local: the end effector's joint and its point in that joint's frame [m].
  // joint_ids: joints whose origins are the link segments' ends (empty: not needed).
  Batch(
    bp::object model,
    bp::object data,
    bp::object cdata,
    bp::object gmodel,
    bp::object gdata,
    bp::object rk_data,
    bp::object flat,
    bp::object other,
    std::size_t ee_joint,
    bp::object ee_local,
    bp::object joint_ids,
    int dim)
  : keep_(bp::make_tuple(model, data, cdata, gmodel, gdata, rk_data))
  , model_(&bp::extract<Model &>(model)())
  , gmodel_(&bp::extract<GeometryModel &>(gmodel)())
  , rk_(&bp::extract<Data &>(rk_data)())
  , data_(pointers<Data>(data, "data"))
  , cdata_(pointers<Data>(cdata, "cdata"))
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
    if (data_.size() != cdata_.size() || data_.size() != gdata_.size())
      throw BadArray("data, cdata and gdata must have one entry per slot");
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

  // Per slot: computeJointJacobians, crba (symmetrised, as the binding returns it), data.J,
  // the end effector point, the segment ends, computeDistances, the obstacle pairs' distances
  // and nearest points, and the first other pair in contact (-1: none).
  void frames(
    bp::object act_o,
    bp::object q_o,
    bp::object mass_o,
    bp::object jfull_o,
    bp::object ee_o,
    bp::object ends_o,
    bp::object dist_o,
    bp::object p1_o,
    bp::object p2_o,
    bp::object contact_o)
  {
    const Py_ssize_t S = static_cast<Py_ssize_t>(slots());
    const Py_ssize_t F = static_cast<Py_ssize_t>(flat_.size());
    Array act(act_o, "act", {-1}, true);
    Array q(q_o, "q", {S, nq_}, false);
    Array mass(mass_o, "mass", {S, nv_, nv_}, false);
    Array jfull(jfull_o, "jfull", {S, 6, nv_}, false);
    Array ee(ee_o, "ee", {S, dim_}, false);
    const bool segments = !joint_ids_.empty();
    const Py_ssize_t n_ends = static_cast<Py_ssize_t>(joint_ids_.size()) + 1;
    Array ends(ends_o, "ends", {S, -1, dim_}, false);
    if (segments && ends.dim(1) != n_ends)
      throw BadArray("ends: dimension 1 must be len(joint_ids) + 1");
    Array dist(dist_o, "dist", {S, F}, false);
    Array p1(p1_o, "p1", {S, F, 3}, false);
    Array p2(p2_o, "p2", {S, F, 3}, false);
    Array contact(contact_o, "contact", {S}, true);
    const Py_ssize_t n_act = act.dim(0);
    for (Py_ssize_t k = 0; k < n_act; ++k)
    {
      const std::int64_t s = act.i()[k];
      if (s < 0 || s >= S)
        throw BadArray("act holds a slot out of range");
      Data & data = *data_[s];
      q_ = Eigen::Map<const Vec>(q.d() + s * nq_, nq_);
      pinocchio::computeJointJacobians(*model_, data, CRef(q_));
      data.M.fill(0.0);
      pinocchio::crba(*model_, data, CRef(q_), pinocchio::Convention::LOCAL);
      data.M.triangularView<Eigen::StrictlyLower>() =
        data.M.transpose().triangularView<Eigen::StrictlyLower>();
      Eigen::Map<Eigen::Matrix<double, -1, -1, Eigen::RowMajor>>(
        mass.d() + s * nv_ * nv_, nv_, nv_) = data.M;
      Eigen::Map<Eigen::Matrix<double, 6, -1, Eigen::RowMajor>>(jfull.d() + s * 6 * nv_, 6, nv_) =
        data.J;
      const Eigen::Vector3d p = data.oMi[ee_joint_].act(ee_local_);
      double * e = ee.d() + s * dim_;
      for (int r = 0; r < dim_; ++r)
        e[r] = p[r];
      if (segments)
      {
        double * row = ends.d() + s * n_ends * dim_;
        for (std::size_t k2 = 0; k2 < joint_ids_.size(); ++k2)
          for (int r = 0; r < dim_; ++r)
            row[k2 * dim_ + r] = data.oMi[joint_ids_[k2]].translation()[r];
        for (int r = 0; r < dim_; ++r)
          row[(n_ends - 1) * dim_ + r] = e[r];
      }
      GeometryData & gdata = *gdata_[s];
      pinocchio::computeDistances(*model_, *cdata_[s], *gmodel_, gdata, q_);
      for (Py_ssize_t f = 0; f < F; ++f)
      {
        const auto & res = gdata.distanceResults[flat_[f]];
        dist.d()[s * F + f] = res.min_distance;
        for (int r = 0; r < 3; ++r)
        {
          p1.d()[(s * F + f) * 3 + r] = res.nearest_points[0][r];
          p2.d()[(s * F + f) * 3 + r] = res.nearest_points[1][r];
        }
      }
      std::int64_t hit = -1;
      for (std::size_t c = 0; c < other_.size(); ++c)
        if (gdata.distanceResults[other_[c]].min_distance <= 0.0)
        {
          hit = static_cast<std::int64_t>(c);
          break;
        }
      contact.i()[s] = hit;
    }
  }

  // out[s] = aba(q[s], v[s], tau[s]) (LOCAL convention, the binding's default).
  void aba(bp::object act_o, bp::object q_o, bp::object v_o, bp::object tau_o, bp::object out_o)
  {
    Array act(act_o, "act", {-1}, true);
    Array q(q_o, "q", {-1, nq_}, false);
    Array v(v_o, "v", {q.dim(0), nv_}, false);
    Array tau(tau_o, "tau", {q.dim(0), nv_}, false);
    Array out(out_o, "out", {q.dim(0), nv_}, false);
    for (Py_ssize_t k = 0; k < act.dim(0); ++k)
    {
      const std::int64_t s = slot(act, k, q.dim(0));
      one_aba(q.d() + s * nq_, v.d() + s * nv_, tau.d() + s * nv_, out.d() + s * nv_);
    }
  }

  // One RK4 stage: qs[s] = integrate(q[s], o[s]); a[s] = aba(qs[s], vs[s], tau[s]);
  // jr[s] = dIntegrate(q[s], o[s], ARG1).
  void stage(
    bp::object act_o,
    bp::object q_o,
    bp::object o_o,
    bp::object vs_o,
    bp::object tau_o,
    bp::object qs_o,
    bp::object a_o,
    bp::object jr_o)
  {
    Array act(act_o, "act", {-1}, true);
    Array q(q_o, "q", {-1, nq_}, false);
    const Py_ssize_t S = q.dim(0);
    Array o(o_o, "o", {S, nv_}, false);
    Array vs(vs_o, "vs", {S, nv_}, false);
    Array tau(tau_o, "tau", {S, nv_}, false);
    Array qs(qs_o, "qs", {S, nq_}, false);
    Array a(a_o, "a", {S, nv_}, false);
    Array jr(jr_o, "jr", {S, nv_, nv_}, false);
    for (Py_ssize_t k = 0; k < act.dim(0); ++k)
    {
      const std::int64_t s = slot(act, k, S);
      one_integrate(q.d() + s * nq_, o.d() + s * nv_, qs.d() + s * nq_);
      one_aba(qs.d() + s * nq_, vs.d() + s * nv_, tau.d() + s * nv_, a.d() + s * nv_);
      q_ = Eigen::Map<const Vec>(q.d() + s * nq_, nq_);
      v_ = Eigen::Map<const Vec>(o.d() + s * nv_, nv_);
      jr_.setZero();
      pinocchio::dIntegrate(*model_, q_, v_, jr_, pinocchio::ARG1);
      Eigen::Map<Eigen::Matrix<double, -1, -1, Eigen::RowMajor>>(jr.d() + s * nv_ * nv_, nv_, nv_) =
        jr_;
    }
  }

  // out[s] = q[s] if bad[s] else integrate(q[s], dq[s]).
  void integrate(
    bp::object act_o, bp::object q_o, bp::object dq_o, bp::object bad_o, bp::object out_o)
  {
    Array act(act_o, "act", {-1}, true);
    Array q(q_o, "q", {-1, nq_}, false);
    const Py_ssize_t S = q.dim(0);
    Array dq(dq_o, "dq", {S, nv_}, false);
    Py_buffer bv{};
    if (PyObject_GetBuffer(bad_o.ptr(), &bv, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) != 0)
    {
      PyErr_Clear();
      throw BadArray("bad: expected a C-contiguous bool array");
    }
    const bool ok = bv.itemsize == 1 && bv.ndim == 1 && bv.shape[0] == S && bv.format
                    && std::string(bv.format) == "?";
    if (!ok)
    {
      PyBuffer_Release(&bv);
      throw BadArray("bad: expected a bool array of one entry per slot");
    }
    const bool * bad = static_cast<const bool *>(bv.buf);
    Array out(out_o, "out", {S, nq_}, false);
    for (Py_ssize_t k = 0; k < act.dim(0); ++k)
    {
      const std::int64_t s = slot(act, k, S);
      if (bad[s])
        std::copy(q.d() + s * nq_, q.d() + (s + 1) * nq_, out.d() + s * nq_);
      else
        one_integrate(q.d() + s * nq_, dq.d() + s * nv_, out.d() + s * nq_);
    }
    PyBuffer_Release(&bv);
  }

private:
  void check_pair(std::size_t k) const
  {
    if (k >= gmodel_->collisionPairs.size())
      throw BadArray("a pair index is not a collision pair of the geometry model");
  }

  static std::int64_t slot(const Array & act, Py_ssize_t k, Py_ssize_t S)
  {
    const std::int64_t s = act.i()[k];
    if (s < 0 || s >= S)
      throw BadArray("act holds a slot out of range");
    return s;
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
  std::vector<Data *> data_, cdata_;
  std::vector<GeometryData *> gdata_;
  std::vector<std::size_t> flat_, other_;
  std::size_t ee_joint_;
  Eigen::Vector3d ee_local_;
  std::vector<std::size_t> joint_ids_;
  int dim_;
  Py_ssize_t nq_, nv_;
  Vec q_, v_, tau_, out_;
  Mat jr_;
};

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
      bp::object, std::size_t, bp::object, bp::object, int>())
    .add_property("slots", &Batch::slots)
    .def("frames", &Batch::frames)
    .def("aba", &Batch::aba)
    .def("stage", &Batch::stage)
    .def("integrate", &Batch::integrate);
}
