// Pinocchio C++ timings on the same footing as benches/core_timing.rs:
// per call = min over REPEAT rounds of the mean over 64 random states x NUMBER loops.
// Built and run by benches/compare_cpp.sh against the headers that PyPI's `pin`
// (+ `cmeel-eigen`) install; header-only (no prebuilt Pinocchio library, whose ABI
// need not match these flags): the models are read from a plain text file that
// benches/export_models.py writes from holodyn's own URDF import, so both
// libraries time the same kinematic tree and inertias. Not part of the test suite.
//
// Model file, one joint per line, in chain order:
//   name kind(R|P) ax ay az  R00 R01 R02 R10 R11 R12 R20 R21 R22  px py pz  m mcx mcy mcz Ixx Ixy Iyy Ixz Iyz Izz
// then a line: tool R00..R22 px py pz   (the end-effector frame in the last body).
#include <chrono>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/algorithm/regressor.hpp>
#include <pinocchio/algorithm/rnea-derivatives.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <fstream>
#include <sstream>

using namespace pinocchio;
using Vec = Eigen::VectorXd;

static const int STATES = 64, REPEAT = 7;

template <class F>
double per_call_us(F f, int number) {
  double best = 1e300;
  for (int r = 0; r < REPEAT; ++r) {
    auto t0 = std::chrono::steady_clock::now();
    for (int k = 0; k < number; ++k)
      for (int s = 0; s < STATES; ++s) f(s);
    auto t1 = std::chrono::steady_clock::now();
    double us = std::chrono::duration<double, std::micro>(t1 - t0).count() / (number * STATES);
    if (us < best) best = us;
  }
  return best;
}

// Builds the chain; axes along ±x, ±y, ±z use Pinocchio's specialised joints
// (what its URDF parser does), others the unaligned ones.
static Model load(const std::string &path) {
  Model model;
  std::ifstream in(path);
  std::string line;
  JointIndex parent = 0;
  while (std::getline(in, line)) {
    std::istringstream ss(line);
    std::string name;
    ss >> name;
    double v[30];
    if (name == "tool") {
      for (int i = 0; i < 12; ++i) ss >> v[i];
      Eigen::Matrix3d R;
      R << v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7], v[8];
      SE3 M(R, Eigen::Vector3d(v[9], v[10], v[11]));
      model.addFrame(Frame("tool", parent, model.frames.size() - 1, M, OP_FRAME));
      break;
    }
    std::string kind;
    ss >> kind;
    for (int i = 0; i < 25; ++i) ss >> v[i];
    Eigen::Vector3d axis(v[0], v[1], v[2]);
    Eigen::Matrix3d R;
    R << v[3], v[4], v[5], v[6], v[7], v[8], v[9], v[10], v[11];
    SE3 placement(R, Eigen::Vector3d(v[12], v[13], v[14]));
    Eigen::Matrix<double, 10, 1> pi;
    for (int i = 0; i < 10; ++i) pi[i] = v[15 + i];
    JointIndex j;
    auto is = [&](int k) { return std::abs(std::abs(axis[k]) - 1.0) < 1e-12; };
    if (kind == "R") {
      if (is(0) && axis[0] > 0) j = model.addJoint(parent, JointModelRX(), placement, name);
      else if (is(1) && axis[1] > 0) j = model.addJoint(parent, JointModelRY(), placement, name);
      else if (is(2) && axis[2] > 0) j = model.addJoint(parent, JointModelRZ(), placement, name);
      else j = model.addJoint(parent, JointModelRevoluteUnaligned(axis), placement, name);
    } else {
      if (is(0) && axis[0] > 0) j = model.addJoint(parent, JointModelPX(), placement, name);
      else if (is(1) && axis[1] > 0) j = model.addJoint(parent, JointModelPY(), placement, name);
      else if (is(2) && axis[2] > 0) j = model.addJoint(parent, JointModelPZ(), placement, name);
      else j = model.addJoint(parent, JointModelPrismaticUnaligned(axis), placement, name);
    }
    model.addJointFrame(j);
    model.appendBodyToJoint(j, Inertia::FromDynamicParameters(pi), SE3::Identity());
    parent = j;
  }
  return model;
}

static void run(const std::string &name, const Model &model, int number) {
  Data data(model);
  const auto fid = model.getFrameId("tool");
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> uq(-3.14159265358979, 3.14159265358979);
  std::normal_distribution<double> nv(0.0, 1.0);
  std::vector<Vec> Q, V, A, T;
  for (int s = 0; s < STATES; ++s) {
    Vec q(model.nq), v(model.nv), a(model.nv);
    for (int i = 0; i < model.nq; ++i) q[i] = uq(rng);
    for (int i = 0; i < model.nv; ++i) { v[i] = nv(rng); a[i] = nv(rng); }
    Q.push_back(q); V.push_back(v); A.push_back(a);
    T.push_back(rnea(model, data, q, v, a));
  }
  Data::Matrix6x J(6, model.nv);
  double sink = 0;
  auto report = [&](const char *algo, double us) { std::printf("%s %s %.4f\n", name.c_str(), algo, us); };
  report("rnea", per_call_us([&](int s) { sink += rnea(model, data, Q[s], V[s], A[s])[0]; }, number));
  report("mass_matrix", per_call_us([&](int s) { sink += crba(model, data, Q[s])(0, 0); }, number));
  report("coriolis_matrix", per_call_us([&](int s) { sink += computeCoriolisMatrix(model, data, Q[s], V[s])(0, 0); }, number));
  report("gravity", per_call_us([&](int s) { sink += computeGeneralizedGravity(model, data, Q[s])[0]; }, number));
  report("forward_dynamics", per_call_us([&](int s) { sink += aba(model, data, Q[s], V[s], T[s])[0]; }, number));
  report("jacobian", per_call_us([&](int s) {
    J.setZero();
    computeFrameJacobian(model, data, Q[s], fid, LOCAL_WORLD_ALIGNED, J);
    sink += J(0, 0);
  }, number));
  report("joint_torque_regressor", per_call_us([&](int s) { sink += computeJointTorqueRegressor(model, data, Q[s], V[s], A[s])(0, 0); }, number));
  if (sink == 12345.678) std::printf("#\n");
}

int main(int argc, char **argv) {
  if (argc < 3) { std::fprintf(stderr, "usage: bench MODELS_DIR NUMBER\n"); return 2; }
  const std::string dir = argv[1];
  const int number = std::atoi(argv[2]);
  for (const char *name : {"ur5", "panda"}) run(name, load(dir + "/" + name + ".txt"), number);
  return 0;
}
