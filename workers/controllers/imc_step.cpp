// One IMC control step as one call: the same ATen operations, in the same order, on
// the same tensors as the Python step in imc.py, so its results are bit-identical.
//
// Why: at these sizes (k = 6-10 hinges, layers of 18-40 units) each torch operation
// costs about 2-3 us from Python and about 0.7 us from C++; a step is 18-40 of them.
// The tensors are views into the controller's flat buffers, made once by imc.py and
// held here; the Python side copies the step's inputs into them and calls command()
// and observe() without arguments.

#include <torch/extension.h>

#include <map>
#include <string>
#include <vector>

namespace {

using Buffers = std::map<std::string, at::Tensor>;

at::Tensor take(const Buffers& b, const std::string& name) {
  auto it = b.find(name);
  TORCH_CHECK(it != b.end(), "IMC step: missing buffer ", name);
  return it->second;
}

// One 3-layer MLP: relu, relu, tanh; its activations and gradients are views.
struct Net {
  at::Tensor W[3], WT[3], b[3], gW[3], gb[3], x, h1, h2, out;

  Net(const Buffers& bufs, const std::string& p) {
    for (int i = 0; i < 3; ++i) {
      const std::string s = std::to_string(i);
      W[i] = take(bufs, p + "W" + s);
      WT[i] = W[i].t();
      b[i] = take(bufs, p + "b" + s);
      gW[i] = take(bufs, p + "gW" + s);
      gb[i] = take(bufs, p + "gb" + s);
    }
    x = take(bufs, p + "x");
    h1 = take(bufs, p + "h1");
    h2 = take(bufs, p + "h2");
    out = take(bufs, p + "out");
  }

  void forward() {
    at::addmv_out(h1, b[0], W[0], x).relu_();
    at::addmv_out(h2, b[1], W[1], h1).relu_();
    at::addmv_out(out, b[2], W[2], h2).tanh_();
  }

  // dL/dparams from g = dL/dout; each bias gradient is the error at its layer's
  // pre-activation, computed in place in its view.
  void backward(const at::Tensor& g, bool output_only) {
    at::tanh_backward_out(gb[2], g, out);
    at::outer_out(gW[2], gb[2], h2);
    if (output_only) return;
    at::mv_out(gb[1], WT[2], gb[2]);
    at::threshold_backward_out(gb[1], gb[1], h2, 0.0);
    at::outer_out(gW[1], gb[1], h1);
    at::mv_out(gb[0], WT[1], gb[1]);
    at::threshold_backward_out(gb[0], gb[0], h1, 0.0);
    at::outer_out(gW[0], gb[0], x);
  }
};

class Step {
 public:
  Step(const Buffers& bufs, double lr, double beta1, double beta2, double weight_decay,
       double eps, bool residual, bool output_only)
      : inv_(bufs, "inv_"),
        fwd_(bufs, "fwd_"),
        lr_(lr), beta1_(beta1), beta2_(beta2), weight_decay_(weight_decay), eps_(eps),
        residual_(residual), output_only_(output_only) {
    y_ = take(bufs, "y");
    r_ = take(bufs, "r");
    r_k_ = take(bufs, "r_k");
    xi_r_ = take(bufs, "xi_r");
    u_ = take(bufs, "u");
    abs_u_ = take(bufs, "abs_u");
    unclipped_ = take(bufs, "unclipped");
    y_next_ = take(bufs, "y_next");
    y_next_k_ = y_next_.narrow(0, 0, r_k_.size(0));
    errors_ = take(bufs, "errors");
    diffs_ = errors_.narrow(0, 0, 2);
    f_err_ = errors_.select(0, 0);
    still_err_ = errors_.select(0, 1);
    g_u_ = take(bufs, "g_u");  // errors[2, :k]
    abs_diffs_ = take(bufs, "abs_diffs");
    err_sums_ = take(bufs, "err_sums");
    one_ = take(bufs, "one");
    params_ = {take(bufs, "learned")};
    grads_ = {take(bufs, "learned_grad")};
    m_ = {take(bufs, "adam_m")};
    v_ = {take(bufs, "adam_v")};
    steps_ = {take(bufs, "adam_step")};
  }

  // u = inv([y, r + e_fb]) (plus r with residual, clipped), then fwd([y, u]).
  // Inputs: y in the inverse and forward inputs' first 2k entries, r_next in r.
  void command(bool feedback) {
    c10::InferenceMode guard;
    if (feedback) {
      // fwd_.out still holds y_pred(t), made at the previous step.
      at::sub_out(xi_r_, fwd_.out, y_);
      xi_r_.add_(r_);
    } else {
      xi_r_.copy_(r_);
    }
    inv_.forward();
    if (residual_) {
      at::add_out(u_, r_k_, inv_.out);
      at::lt_out(unclipped_, at::abs_out(abs_u_, u_), 1.0);
      u_.clamp_(-1.0, 1.0);
    }
    fwd_.forward();
  }

  // Learn from y(t+1) (in y_next; r holds r(t+1)): the step's three errors, their
  // per-trial |sums|, both networks' gradients by hand, one fused Adam step.
  void observe() {
    c10::InferenceMode guard;
    at::sub_out(f_err_, fwd_.out, y_next_);      // y_pred(t+1) - y(t+1)
    at::sub_out(still_err_, y_next_, y_);        // the "no change" predictor's error
    at::sub_out(g_u_, y_next_k_, r_k_);          // phi(t+1) - phi_ref(t+1)
    err_sums_.add_(at::abs_out(abs_diffs_, diffs_));
    if (residual_) g_u_.mul_(unclipped_);
    fwd_.backward(f_err_, output_only_);
    inv_.backward(g_u_, output_only_);
    steps_[0].add_(one_);
    at::_fused_adam_(params_, grads_, m_, v_, {}, steps_, lr_, beta1_, beta2_,
                     weight_decay_, eps_, false, false);
  }

 private:
  Net inv_, fwd_;
  double lr_, beta1_, beta2_, weight_decay_, eps_;
  bool residual_, output_only_;
  at::Tensor y_, r_, r_k_, xi_r_, u_, abs_u_, unclipped_, y_next_, y_next_k_, errors_,
      diffs_, f_err_, still_err_, g_u_, abs_diffs_, err_sums_, one_;
  std::vector<at::Tensor> params_, grads_, m_, v_, steps_;
};

}  // namespace

PYBIND11_MODULE(TORCH_EXTENSION_NAME, m) {
  py::class_<Step>(m, "Step")
      .def(py::init<const Buffers&, double, double, double, double, double, bool, bool>())
      .def("command", &Step::command)
      .def("observe", &Step::observe);
}
