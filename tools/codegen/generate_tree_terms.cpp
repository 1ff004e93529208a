// Traces Pinocchio's crba and rnea on a URDF tree with CppADCodeGen and prints the
// plate-coordinate projection of both as straight-line C, with the model's numeric
// content as inputs (see README.md, "What it generates").
//
//   generate_tree_terms ROBOT.urdf OUT_DIR
//
// The base is fixed, so the tree's mass matrix is block-diagonal over its branches
// (the subtrees hanging from the base) and each branch's rnea involves only its own
// joints: M = Σ_b S_bᵀ·M_b·S_b and h = Σ_b S_bᵀ·τ_b. Each distinct branch structure
// (joint types and parents; the R4 has two: a leg and the plate's chain) is traced
// once, on a model holding that branch alone, into OUT_DIR/branch_<k>.c: a function of
// x = [p_b, armature_b, gravity, q_b, v_b, S_b (row-major), a0_b] giving the branch's
// share of y = [M00, M01, M02, M11, M12, M22, h0, h1, h2]. OUT_DIR/terms.json says
// which joints use which structure, the input layouts, and the whole tree's topology
// (names, types, parents, in Pinocchio's order) the code is valid for.
//
// Parameter vector p of the whole tree (r4pin/tree_terms.py reads it from a pin.Model):
//   for each joint j = 1 .. njoints-1, kPerJoint numbers:
//     jointPlacements[j]: rotation R (row-major, 9), translation (3);
//     inertias[j]: mass (1), lever c (3), rotational inertia about c in Symmetric3's
//       storage order Ixx, Iyx, Iyy, Izx, Izy, Izz (6);
//   then armature (nv), then gravity's linear part (3). A branch's x uses the same
//   order for its own joints.
// Joint types (axis-aligned revolute or prismatic joints only, whose type fixes the
// axis) and the parents are baked in.

#include "pinocchio/codegen/cppadcg.hpp"  // first: Pinocchio's scalar traits for CppADCodeGen

#include "pinocchio/algorithm/crba.hpp"
#include "pinocchio/algorithm/rnea.hpp"
#include "pinocchio/multibody.hpp"
#include "pinocchio/parsers/urdf.hpp"

#include <cppad/cg/configure.hpp>

#include <algorithm>
#include <fstream>
#include <iostream>
#include <limits>
#include <set>
#include <sstream>
#include <string>
#include <vector>

namespace
{
  using CGScalar = CppAD::cg::CG<double>;
  using ADScalar = CppAD::AD<CGScalar>;
  using ADModel = pinocchio::ModelTpl<ADScalar>;
  using ADData = pinocchio::DataTpl<ADScalar>;
  using ADVector = Eigen::Matrix<ADScalar, Eigen::Dynamic, 1>;
  using ADMatrix = Eigen::Matrix<ADScalar, Eigen::Dynamic, Eigen::Dynamic>;
  using ADSE3 = pinocchio::SE3Tpl<ADScalar>;
  using ADInertia = pinocchio::InertiaTpl<ADScalar>;
  using ADSymmetric3 = pinocchio::Symmetric3Tpl<ADScalar>;

  constexpr int kPlacement = 12;  // R (9), translation (3)
  constexpr int kInertia = 10;    // mass, lever (3), Symmetric3 (6)
  constexpr int kPerJoint = kPlacement + kInertia;
  constexpr int kTask = 3;        // plate coordinates: columns of S

  // Where each input block starts in x.
  struct Layout
  {
    int n_parameters, q, v, s, a0, size;

    explicit Layout(const pinocchio::Model & model)
    {
      n_parameters = kPerJoint * (model.njoints - 1) + model.nv + 3;
      q = n_parameters;
      v = q + model.nq;
      s = v + model.nv;
      a0 = s + kTask * model.nv;
      size = a0 + model.nv;
    }
  };

  // Overwrite the cast model's numeric content with the independent variables p.
  void setParameters(ADModel & model, const ADVector & x)
  {
    int k = 0;
    for (int j = 1; j < model.njoints; ++j)
    {
      ADSE3::Matrix3 rotation;
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c)
          rotation(r, c) = x[k + 3 * r + c];
      const ADSE3::Vector3 translation = x.segment<3>(k + 9);
      model.jointPlacements[j] = ADSE3(rotation, translation);
      k += kPlacement;
      const ADScalar mass = x[k];
      const ADInertia::Vector3 lever = x.segment<3>(k + 1);
      const ADSymmetric3::Vector6 lower = x.segment<6>(k + 4);
      model.inertias[j] = ADInertia(mass, lever, ADSymmetric3(lower));
      k += kInertia;
    }
    model.armature = x.segment(k, model.nv);
    k += model.nv;
    model.gravity.linear(x.segment<3>(k));
    model.gravity.angular().setZero();
  }

  // y = [upper triangle of Sᵀ·M·S, Sᵀ·tau] from the traced algorithms.
  ADVector reducedTerms(const ADModel & model, const Layout & layout, const ADVector & x)
  {
    const int nv = model.nv;
    ADData data(model);
    const ADVector q = x.segment(layout.q, model.nq);
    const ADVector v = x.segment(layout.v, nv);
    const ADVector a0 = x.segment(layout.a0, nv);
    ADMatrix s(nv, kTask);
    for (int r = 0; r < nv; ++r)
      for (int c = 0; c < kTask; ++c)
        s(r, c) = x[layout.s + kTask * r + c];

    ADMatrix mass = pinocchio::crba(model, data, q);  // upper triangle only
    mass.triangularView<Eigen::StrictlyLower>() = mass.transpose();
    const ADVector tau = pinocchio::rnea(model, data, q, v, a0);

    const ADMatrix reduced = s.transpose() * (mass * s);
    const ADVector bias = s.transpose() * tau;
    ADVector y(9);
    y << reduced(0, 0), reduced(0, 1), reduced(0, 2), reduced(1, 1), reduced(1, 2),
      reduced(2, 2), bias(0), bias(1), bias(2);
    return y;
  }

  std::string jsonString(const std::string & text)
  {
    std::string out = "\"";
    for (const char c : text)
    {
      if (c == '"' || c == '\\')
        out += '\\';
      out += c;
    }
    return out + "\"";
  }

  // A child of the base and the joints below it: contiguous in Pinocchio's depth-first order.
  struct Branch
  {
    int first, size;
    std::string signature;  // joint types and parents relative to the branch
  };

  std::vector<Branch> findBranches(const pinocchio::Model & model)
  {
    std::vector<Branch> branches;
    for (int j = 1; j < model.njoints; ++j)
    {
      const int parent = static_cast<int>(model.parents[j]);
      if (parent == 0)
        branches.push_back({j, 0, ""});
      Branch & b = branches.back();
      b.signature += model.joints[j].shortname() + "<" + std::to_string(parent == 0 ? 0 : parent - b.first + 1) + " ";
      b.size += 1;
    }
    return branches;
  }

  // A model of the branch alone on the fixed base (the numbers are placeholders: all become inputs).
  pinocchio::Model branchModel(const pinocchio::Model & model, const Branch & b)
  {
    pinocchio::Model sub;
    for (int k = 0; k < b.size; ++k)
    {
      const int j = b.first + k;
      const int parent = model.parents[j] == 0 ? 0 : static_cast<int>(model.parents[j]) - b.first + 1;
      const auto id = sub.addJoint(parent, model.joints[j], model.jointPlacements[j], model.names[j]);
      sub.appendBodyToJoint(id, model.inertias[j], pinocchio::SE3::Identity());
    }
    return sub;
  }

  // The C statements computing y from x for one branch model.
  std::string traceBranch(const pinocchio::Model & branch, const Layout & layout)
  {
    ADModel ad_model = branch.cast<ADScalar>();
    ADVector x = ADVector::Zero(layout.size);
    CppAD::Independent(x);
    setParameters(ad_model, x);
    ADVector y = reducedTerms(ad_model, layout, x);
    CppAD::ADFun<CGScalar> fun(x, y);
    fun.optimize();

    CppAD::cg::CodeHandler<double> handler;
    CppAD::vector<CGScalar> inputs(layout.size);
    handler.makeVariables(inputs);
    CppAD::vector<CGScalar> outputs = fun.Forward(0, inputs);
    CppAD::cg::LanguageC<double> language("double");
    language.setParameterPrecision(std::numeric_limits<double>::max_digits10);  // constants exact
    CppAD::cg::LangCDefaultVariableNameGenerator<double> names("y", "x", "v");
    std::ostringstream code;
    handler.generateCode(code, language, outputs, names);
    return code.str();
  }

  std::string layoutJson(const Layout & layout)
  {
    std::ostringstream out;
    out << "{\"p\": [0, " << layout.q << "], \"q\": [" << layout.q << ", " << layout.v << "], \"v\": ["
        << layout.v << ", " << layout.s << "], \"s\": [" << layout.s << ", " << layout.a0
        << "], \"a0\": [" << layout.a0 << ", " << layout.size << "]}";
    return out.str();
  }

  std::string metadata(
    const pinocchio::Model & model,
    const std::vector<Branch> & branches,
    const std::vector<std::string> & structures)
  {
    const Layout layout(model);
    std::ostringstream out;
    out << "{\n  \"pinocchio\": " << jsonString(PINOCCHIO_VERSION)
        << ",\n  \"cppadcg\": " << jsonString(CPPAD_CG_VERSION) << ",\n  \"nq\": " << model.nq
        << ",\n  \"nv\": " << model.nv << ",\n  \"parameters_per_joint\": " << kPerJoint
        << ",\n  \"n_parameters\": " << layout.n_parameters
        << ",\n  \"armature\": " << kPerJoint * (model.njoints - 1)
        << ",\n  \"gravity\": " << kPerJoint * (model.njoints - 1) + model.nv
        << ",\n  \"n_outputs\": 9,\n  \"structures\": [";
    for (size_t k = 0; k < structures.size(); ++k)
    {
      const Branch & b = *std::find_if(
        branches.begin(), branches.end(), [&](const Branch & c) { return c.signature == structures[k]; });
      out << (k ? "," : "") << "\n    {\"source\": \"branch_" << k << ".c\", \"joints\": " << b.size
          << ", \"inputs\": " << layoutJson(Layout(branchModel(model, b))) << "}";
    }
    out << "\n  ],\n  \"branches\": [";
    for (size_t k = 0; k < branches.size(); ++k)
    {
      const Branch & b = branches[k];
      const auto structure = std::find(structures.begin(), structures.end(), b.signature) - structures.begin();
      out << (k ? "," : "") << "\n    {\"structure\": " << structure << ", \"first_joint\": " << b.first
          << ", \"idx_v\": " << model.idx_vs[b.first] << ", \"parameters\": " << kPerJoint * (b.first - 1)
          << "}";
    }
    out << "\n  ],\n  \"joints\": [";
    for (int j = 1; j < model.njoints; ++j)
    {
      out << (j > 1 ? "," : "") << "\n    {\"name\": " << jsonString(model.names[j])
          << ", \"type\": " << jsonString(model.joints[j].shortname())
          << ", \"parent\": " << model.parents[j] << ", \"idx_q\": " << model.idx_qs[j]
          << ", \"idx_v\": " << model.idx_vs[j] << "}";
    }
    out << "\n  ]\n}\n";
    return out.str();
  }

  bool writeFile(const std::string & path, const std::string & text)
  {
    std::ofstream file(path);
    file << text;
    return static_cast<bool>(file);
  }

  // The joint types whose axis the type fixes (no joint-model parameters to bake in).
  bool supportedJoint(const std::string & type)
  {
    static const std::set<std::string> types = {
      "JointModelRX", "JointModelRY", "JointModelRZ", "JointModelPX", "JointModelPY", "JointModelPZ"};
    return types.count(type) > 0;
  }
} // namespace

int main(int argc, char ** argv)
{
  if (argc != 3)
  {
    std::cerr << "usage: " << argv[0] << " ROBOT.urdf OUT_DIR\n";
    return 2;
  }
  const std::string out_dir = argv[2];
  pinocchio::Model model;
  pinocchio::urdf::buildModel(argv[1], model);
  for (int j = 1; j < model.njoints; ++j)
  {
    if (!supportedJoint(model.joints[j].shortname()))
    {
      std::cerr << argv[1] << ": joint " << model.names[j] << " is a " << model.joints[j].shortname()
                << "; only axis-aligned revolute and prismatic joints are supported\n";
      return 1;
    }
  }
  if (!model.mimicking_joints.empty())
  {
    std::cerr << argv[1] << ": mimic joints are not supported\n";
    return 1;
  }

  const std::vector<Branch> branches = findBranches(model);
  std::vector<std::string> structures;
  for (const Branch & b : branches)
  {
    if (std::find(structures.begin(), structures.end(), b.signature) != structures.end())
      continue;
    const pinocchio::Model branch = branchModel(model, b);
    const std::string path = out_dir + "/branch_" + std::to_string(structures.size()) + ".c";
    if (!writeFile(path, traceBranch(branch, Layout(branch))))
    {
      std::cerr << "cannot write " << path << "\n";
      return 1;
    }
    structures.push_back(b.signature);
  }
  if (!writeFile(out_dir + "/terms.json", metadata(model, branches, structures)))
  {
    std::cerr << "cannot write " << out_dir << "/terms.json\n";
    return 1;
  }
  return 0;
}
