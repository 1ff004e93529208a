// Traces Pinocchio's crba and rnea on a URDF tree with CppADCodeGen and prints the
// plate-coordinate projection of both as straight-line C, with the model's numeric
// content as inputs (see README.md, "What it generates").
//
//   generate_tree_terms ROBOT.urdf OUT.c OUT.json
//
// The generated function maps x = [p, q, v, S (row-major), a0] to
// y = [M00, M01, M02, M11, M12, M22, h0, h1, h2], with M = Sᵀ·crba(q)·S and
// h = Sᵀ·rnea(q, v, a0). OUT.json records the input layout and the joint topology
// the code is valid for (names, types, parents, in Pinocchio's order).
//
// Parameter vector p (the one order; r4pin/tree_terms.py reads it from a pin.Model):
//   for each joint j = 1 .. njoints-1, PARAMETERS_PER_JOINT numbers:
//     jointPlacements[j]: rotation R (row-major, 9), translation (3);
//     inertias[j]: mass (1), lever c (3), rotational inertia about c in Symmetric3's
//       storage order Ixx, Iyx, Iyy, Izx, Izy, Izz (6);
//   then armature (nv), then gravity's linear part (3).
// Joint types, axes and the tree's parents are fixed by the URDF and baked in.

#include "pinocchio/codegen/cppadcg.hpp"  // first: Pinocchio's scalar traits for CppADCodeGen

#include "pinocchio/algorithm/crba.hpp"
#include "pinocchio/algorithm/rnea.hpp"
#include "pinocchio/multibody.hpp"
#include "pinocchio/parsers/urdf.hpp"

#include <cppad/cg/configure.hpp>

#include <fstream>
#include <iostream>
#include <limits>
#include <sstream>
#include <string>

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

  std::string metadata(const pinocchio::Model & model, const Layout & layout, size_t temporaries)
  {
    std::ostringstream out;
    out << "{\n  \"pinocchio\": " << jsonString(PINOCCHIO_VERSION)
        << ",\n  \"cppadcg\": " << jsonString(CPPAD_CG_VERSION)
        << ",\n  \"nq\": " << model.nq << ",\n  \"nv\": " << model.nv
        << ",\n  \"parameters_per_joint\": " << kPerJoint
        << ",\n  \"n_parameters\": " << layout.n_parameters << ",\n  \"inputs\": {\"p\": [0, "
        << layout.q << "], \"q\": [" << layout.q << ", " << layout.v << "], \"v\": [" << layout.v
        << ", " << layout.s << "], \"s\": [" << layout.s << ", " << layout.a0 << "], \"a0\": ["
        << layout.a0 << ", " << layout.size << "]},\n  \"n_outputs\": 9,\n  \"temporaries\": "
        << temporaries << ",\n  \"joints\": [";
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
} // namespace

int main(int argc, char ** argv)
{
  if (argc != 4)
  {
    std::cerr << "usage: " << argv[0] << " ROBOT.urdf OUT.c OUT.json\n";
    return 2;
  }
  pinocchio::Model model;
  pinocchio::urdf::buildModel(argv[1], model);
  if (model.nq != model.nv || !model.mimicking_joints.empty())
  {
    std::cerr << argv[1] << ": only trees of one-degree-of-freedom joints without mimic joints\n";
    return 1;
  }
  const Layout layout(model);

  ADModel ad_model = model.cast<ADScalar>();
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

  if (!writeFile(argv[2], code.str())
      || !writeFile(argv[3], metadata(model, layout, handler.getTemporaryVariableCount())))
  {
    std::cerr << "cannot write " << argv[2] << " or " << argv[3] << "\n";
    return 1;
  }
  return 0;
}
