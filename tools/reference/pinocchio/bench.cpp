// Pinocchio's side of `tools/reference/pinocchio/run.sh`: the model quantities `rac-bench model`
// times, on the same chain at the same states, timed the same way.
//
//   bench URDF BASE TIP STATES BATCH SAMPLES SEED
//
// The chain BASE -> TIP is kept and every other joint locked at 0 (buildReducedModel), as the
// project's model does. STATES joint states are drawn with the xorshift64 generator of
// `rac-bench model` (same SEED, same order: q within the joint limits clipped to [-pi, pi],
// q' in [-1, 1] rad/s, q'' in [-2, 2] rad/s^2; tau = rnea(q, q', q'') for ABA) and cycled.
// Each sample times BATCH calls; the minimum, median and 90th percentile of the per-call
// averages of SAMPLES samples are printed [ns], per variant, as one JSON object on stdout.
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/compute-all-terms.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/model.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/parsers/urdf.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

namespace pin = pinocchio;
using Eigen::VectorXd;

// Keeps a result alive without storing it (Google Benchmark's DoNotOptimize).
template <class T>
inline void keep(const T& x) { asm volatile("" : : "r"(&x) : "memory"); }

// xorshift64, as `rac-bench model` draws its states: uniform in [0, 1).
struct XorShift
{
  unsigned long long s;
  double next()
  {
    s ^= s << 13;
    s ^= s >> 7;
    s ^= s << 17;
    return (double)(s >> 11) / 9007199254740992.0;
  }
};

struct Stats
{
  double min, median, p90;
};

template <class F>
Stats time(int n_states, long batch, int samples, F f)
{
  for (int k = 0; k < n_states; ++k) f(k);  // warm-up
  std::vector<double> ns(samples);
  int k = 0;
  for (int s = 0; s < samples; ++s)
  {
    auto t0 = std::chrono::steady_clock::now();
    for (long i = 0; i < batch; ++i)
    {
      f(k);
      k = k + 1 == n_states ? 0 : k + 1;
    }
    auto t1 = std::chrono::steady_clock::now();
    ns[s] = std::chrono::duration<double, std::nano>(t1 - t0).count() / (double)batch;
  }
  std::sort(ns.begin(), ns.end());
  return {ns[0], ns[samples / 2], ns[std::min(samples - 1, (samples * 9) / 10)]};
}

int main(int argc, char** argv)
{
  if (argc != 8)
  {
    std::fprintf(stderr, "usage: %s URDF BASE TIP STATES BATCH SAMPLES SEED\n", argv[0]);
    return 2;
  }
  const std::string urdf = argv[1], base = argv[2], tip = argv[3];
  const int n_states = std::atoi(argv[4]);
  const long batch = std::atol(argv[5]);
  const int samples = std::atoi(argv[6]);
  if (n_states < 1 || batch < 1 || samples < 1)
  {
    std::fprintf(stderr, "STATES, BATCH and SAMPLES must be positive integers\n");
    return 2;
  }

  pin::Model full;
  pin::urdf::buildModel(urdf, full);
  for (const std::string& link : {base, tip})
    if (!full.existFrame(link, pin::BODY))
    {
      std::fprintf(stderr, "%s: no link '%s'\n", urdf.c_str(), link.c_str());
      return 2;
    }
  const pin::JointIndex jb = full.frames[full.getFrameId(base, pin::BODY)].parentJoint;
  const pin::JointIndex jt = full.frames[full.getFrameId(tip, pin::BODY)].parentJoint;
  const std::vector<pin::JointIndex>& path = full.supports[jt];
  const auto from = std::find(path.begin(), path.end(), jb);
  if (from == path.end())
  {
    std::fprintf(stderr, "%s: '%s' is not on the path to '%s'\n", urdf.c_str(), base.c_str(), tip.c_str());
    return 2;
  }
  std::vector<pin::JointIndex> lock;
  for (pin::JointIndex j = 1; j < (pin::JointIndex)full.njoints; ++j)
    if (std::find(from + 1, path.end(), j) == path.end()) lock.push_back(j);
  pin::Model model;
  pin::buildReducedModel(full, lock, pin::neutral(full), model);
  model.gravity.linear(Eigen::Vector3d(0, 0, -9.81));
  pin::Data data(model);
  const int nv = model.nv;
  if (model.nq != nv)
  {
    std::fprintf(stderr, "%s: expected revolute and prismatic joints only on the chain (nq = nv)\n", urdf.c_str());
    return 2;
  }
  const pin::FrameIndex fid = model.getFrameId(tip, pin::BODY);
  const pin::JointIndex jid = model.frames[fid].parentJoint;

  XorShift rng{std::strtoull(argv[7], nullptr, 10)};
  std::vector<VectorXd> qs(n_states), vs(n_states), as(n_states), taus(n_states);
  for (int k = 0; k < n_states; ++k)
  {
    qs[k].resize(nv);
    vs[k].resize(nv);
    as[k].resize(nv);
    for (int i = 0; i < nv; ++i)
    {
      const double lo = std::max(-M_PI, model.lowerPositionLimit[i]);
      const double hi = std::min(M_PI, model.upperPositionLimit[i]);
      qs[k][i] = lo + (hi - lo) * rng.next();
    }
    for (int i = 0; i < nv; ++i) vs[k][i] = 2.0 * rng.next() - 1.0;
    for (int i = 0; i < nv; ++i) as[k][i] = 2.0 * (2.0 * rng.next() - 1.0);
    taus[k] = pin::rnea(model, data, qs[k], vs[k], as[k]);
  }

  pin::Data::Matrix6x J = pin::Data::Matrix6x::Zero(6, nv), dJ = J;
  const VectorXd zero = VectorXd::Zero(nv);
  // J'q' of the tip in the world frame (screw form, reference point the world origin) from
  // forwardKinematics(q, q', 0): the joint's acceleration moved to the world frame.
  auto jdot_qd = [&]() { return data.oMi[jid].act(data.a[jid]); };

  std::printf("{\"pinocchio\":\"%s\",\"nv\":%d,\"nframes\":%d,\"states\":%d,\"batch\":%ld,\"samples\":%d,\"check\":{",
              PINOCCHIO_VERSION, nv, (int)model.nframes, n_states, batch, samples);
  std::printf("\"rnea_tau0\":[");
  for (int i = 0; i < nv; ++i) std::printf("%s%.17g", i ? "," : "", taus[0][i]);
  pin::forwardKinematics(model, data, qs[0], vs[0], zero);
  const pin::Motion a0 = jdot_qd();
  std::printf("],\"jdot_qd0\":[%.17g,%.17g,%.17g,%.17g,%.17g,%.17g]},\"quantities\":{", a0.angular()[0],
              a0.angular()[1], a0.angular()[2], a0.linear()[0], a0.linear()[1], a0.linear()[2]);

  const char* quantity_sep = "";
  const char* variant_sep = "";
  auto quantity = [&](const char* name) {
    std::printf("%s\"%s\":{", quantity_sep, name);
    quantity_sep = "},";
    variant_sep = "";
  };
  auto variant = [&](const char* name, auto f) {
    const Stats s = time(n_states, batch, samples, f);
    std::printf("%s\"%s\":{\"min_ns\":%.2f,\"median_ns\":%.2f,\"p90_ns\":%.2f}", variant_sep, name, s.min, s.median,
                s.p90);
    variant_sep = ",";
    std::fflush(stdout);
  };

  quantity("fk");
  variant("forwardKinematics + updateFramePlacement(tip)", [&](int k) {
    pin::forwardKinematics(model, data, qs[k]);
    keep(pin::updateFramePlacement(model, data, fid));
  });
  variant("framesForwardKinematics (all frames)", [&](int k) {
    pin::framesForwardKinematics(model, data, qs[k]);
    keep(data.oMf[fid]);
  });
  quantity("jacobian");
  variant("computeJointJacobians + getJointJacobian(WORLD)", [&](int k) {
    pin::computeJointJacobians(model, data, qs[k]);
    pin::getJointJacobian(model, data, jid, pin::WORLD, J);
    keep(J);
  });
  variant("computeFrameJacobian(tip, WORLD)", [&](int k) {
    pin::computeFrameJacobian(model, data, qs[k], fid, pin::WORLD, J);
    keep(J);
  });
  quantity("jdot_qd");
  variant("forwardKinematics(q, v, 0), tip acceleration to WORLD", [&](int k) {
    pin::forwardKinematics(model, data, qs[k], vs[k], zero);
    keep(jdot_qd());
  });
  variant("computeJointJacobiansTimeVariation + getJointJacobianTimeVariation(WORLD) * v", [&](int k) {
    pin::computeJointJacobiansTimeVariation(model, data, qs[k], vs[k]);
    pin::getJointJacobianTimeVariation(model, data, jid, pin::WORLD, dJ);
    const Eigen::Matrix<double, 6, 1> a = dJ * vs[k];
    keep(a);
  });
  quantity("mass_matrix");
  variant("crba(LOCAL)", [&](int k) { keep(pin::crba(model, data, qs[k], pin::Convention::LOCAL)); });
  variant("crba(WORLD)", [&](int k) { keep(pin::crba(model, data, qs[k], pin::Convention::WORLD)); });
  quantity("coriolis_gravity");
  variant("nonLinearEffects (C q' + G summed)", [&](int k) { keep(pin::nonLinearEffects(model, data, qs[k], vs[k])); });
  variant("rnea(q, v, 0) (C q' + G summed)", [&](int k) { keep(pin::rnea(model, data, qs[k], vs[k], zero)); });
  variant("nonLinearEffects + computeGeneralizedGravity (C q' and G apart)", [&](int k) {
    keep(pin::nonLinearEffects(model, data, qs[k], vs[k]));
    keep(pin::computeGeneralizedGravity(model, data, qs[k]));
  });
  quantity("rnea");
  variant("rnea", [&](int k) { keep(pin::rnea(model, data, qs[k], vs[k], as[k])); });
  quantity("aba");
  variant("aba(LOCAL)", [&](int k) { keep(pin::aba(model, data, qs[k], vs[k], taus[k], pin::Convention::LOCAL)); });
  variant("aba(WORLD)", [&](int k) { keep(pin::aba(model, data, qs[k], vs[k], taus[k], pin::Convention::WORLD)); });
  quantity("per_tick");
  variant("computeAllTerms + tip frame + getJointJacobian + getJointJacobianTimeVariation * v", [&](int k) {
    pin::computeAllTerms(model, data, qs[k], vs[k]);
    keep(pin::updateFramePlacement(model, data, fid));
    pin::getJointJacobian(model, data, jid, pin::WORLD, J);
    pin::getJointJacobianTimeVariation(model, data, jid, pin::WORLD, dJ);
    const Eigen::Matrix<double, 6, 1> twist = J * vs[k], a = dJ * vs[k];
    keep(twist);
    keep(a);
  });
  variant("forwardKinematics(q, v, 0) + tip frame + crba(WORLD) + getJointJacobian + nonLinearEffects + computeGeneralizedGravity", [&](int k) {
    pin::forwardKinematics(model, data, qs[k], vs[k], zero);
    keep(pin::updateFramePlacement(model, data, fid));
    keep(data.oMi[jid].act(data.v[jid]));
    keep(jdot_qd());
    keep(pin::crba(model, data, qs[k], pin::Convention::WORLD));
    pin::getJointJacobian(model, data, jid, pin::WORLD, J);
    keep(J);
    keep(pin::nonLinearEffects(model, data, qs[k], vs[k]));
    keep(pin::computeGeneralizedGravity(model, data, qs[k]));
  });
  std::printf("}}}\n");
  return 0;
}
