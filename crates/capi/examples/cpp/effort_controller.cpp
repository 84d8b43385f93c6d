// A TD-DOB effort controller shaped like a ros2_control controller (on_configure,
// on_activate, update(time, period) on loaned state and command interfaces), without ROS:
// the types below stand in for controller_interface's, and a small "hardware" (the paper's
// plant 2, m qdd + b qd + k q = tau + d, integrated by RK4) and a controller-manager loop at
// 1 kHz drive it. The law comes from a scene file; the estimator from the same scene.
//
//   effort_controller SCENE [--trace FILE]
//
// Exit status 0 when the joint settles on the scene's step reference with the disturbance
// rejected, 1 otherwise.
#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "tddob.hpp"

// What controller_interface would give: return codes, time, and loaned interfaces (a handle
// to one double that the hardware owns).
enum class CallbackReturn { SUCCESS, ERROR };
enum class return_type { OK, ERROR };
struct Time {
    double seconds;
};
struct Duration {
    double seconds;
};
struct LoanedStateInterface {
    const double* value;
    double get_value() const { return *value; }
};
struct LoanedCommandInterface {
    double* value;
    void set_value(double v) { *value = v; }
};

// The controller. Everything that allocates happens in on_configure; update() is the
// real-time path: no allocation, no exception, no lock, no system call.
class TddobEffortController {
public:
    CallbackReturn on_configure(const std::string& scene, const std::vector<std::string>& set) {
        try {
            controller_.reset(new tddob::Controller(tddob::Controller::from_scene(scene, set)));
            estimator_.reset(new tddob::Estimator(tddob::Estimator::from_scene(scene, set)));
        } catch (const tddob::Error& e) {
            std::fprintf(stderr, "on_configure: %s\n", e.what());
            return CallbackReturn::ERROR;
        }
        const std::size_t n = controller_->joints();
        q_.assign(n, 0.0);
        qd_.assign(n, 0.0);
        qdd_.assign(n, 0.0);
        tau_.assign(n, 0.0);
        tau_prev_.assign(n, 0.0);
        tau_ext_.assign(n, 0.0);
        return CallbackReturn::SUCCESS;
    }

    // The hardware's interfaces, as the controller manager assigns them (one joint per entry).
    void assign_interfaces(std::vector<LoanedStateInterface> position,
                           std::vector<LoanedStateInterface> velocity,
                           std::vector<LoanedStateInterface> acceleration,
                           std::vector<LoanedCommandInterface> effort) {
        position_ = std::move(position);
        velocity_ = std::move(velocity);
        acceleration_ = std::move(acceleration);
        effort_ = std::move(effort);
    }

    CallbackReturn on_activate() {
        if (position_.size() != q_.size() || effort_.size() != q_.size()) return CallbackReturn::ERROR;
        controller_->reset();
        estimator_->reset();
        tau_prev_.assign(q_.size(), 0.0);
        return CallbackReturn::SUCCESS;
    }

    // One cycle of the controller manager. `period` must be the law's T: the TD-DOB's
    // estimate is the torque of the last period, so a missed or stretched cycle is an error.
    return_type update(const Time& /*time*/, const Duration& period) noexcept {
        if (std::fabs(period.seconds - controller_->period()) > 1e-3 * controller_->period()) {
            return return_type::ERROR;
        }
        for (std::size_t i = 0; i < q_.size(); i++) {
            q_[i] = position_[i].get_value();
            qd_[i] = velocity_[i].get_value();
            qdd_[i] = acceleration_[i].get_value();
        }
        if (estimator_->update(q_.data(), qd_.data(), tau_prev_.data(), tau_ext_.data()) != TDDOB_OK) {
            return return_type::ERROR;
        }
        // NULL q_ref: the scene's reference at t = k*T.
        if (controller_->step(q_.data(), qd_.data(), qdd_.data(), nullptr, nullptr, nullptr,
                              tau_.data()) != TDDOB_OK) {
            return return_type::ERROR;
        }
        for (std::size_t i = 0; i < q_.size(); i++) {
            effort_[i].set_value(tau_[i]);
            tau_prev_[i] = tau_[i];
        }
        return return_type::OK;
    }

    const std::vector<double>& torque() const { return tau_; }
    const std::vector<double>& external_torque() const { return tau_ext_; }

private:
    std::unique_ptr<tddob::Controller> controller_;
    std::unique_ptr<tddob::Estimator> estimator_;
    std::vector<LoanedStateInterface> position_, velocity_, acceleration_;
    std::vector<LoanedCommandInterface> effort_;
    std::vector<double> q_, qd_, qdd_, tau_, tau_prev_, tau_ext_;
};

// The hardware: the paper's plant 2 (m = 1, b = 2, k = 10) with a -1 N step and a 0.5 N sine
// at 0.2 Hz of external force, an exact accelerometer, and the effort held over each period.
class Plant {
public:
    double q = 0.0, qd = 0.0, qdd = 0.0, effort = 0.0;

    static double disturbance(double t) { return -1.0 + 0.5 * std::sin(2.0 * M_PI * 0.2 * t); }

    double acceleration(double x, double v, double t) const {
        return (effort + disturbance(t) - 2.0 * v - 10.0 * x) / 1.0;
    }

    void write(double t, double period) {  // RK4, 10 steps per period
        const int steps = 10;
        const double h = period / steps;
        for (int s = 0; s < steps; s++) {
            double ts = t + s * h;
            double k1x = qd, k1v = acceleration(q, qd, ts);
            double k2x = qd + 0.5 * h * k1v, k2v = acceleration(q + 0.5 * h * k1x, k2x, ts + 0.5 * h);
            double k3x = qd + 0.5 * h * k2v, k3v = acceleration(q + 0.5 * h * k2x, k3x, ts + 0.5 * h);
            double k4x = qd + h * k3v, k4v = acceleration(q + h * k3x, k4x, ts + h);
            q += h / 6.0 * (k1x + 2 * k2x + 2 * k3x + k4x);
            qd += h / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v);
        }
        qdd = acceleration(q, qd, t + period);  // what the accelerometer reads at the next sample
    }
};

int main(int argc, char** argv) {
    if (argc < 2) {
        std::fprintf(stderr, "usage: effort_controller SCENE [--trace FILE]\n");
        return 2;
    }
    const std::string scene = argv[1];
    const char* trace_path = argc >= 4 && std::strcmp(argv[2], "--trace") == 0 ? argv[3] : nullptr;
    // The scene's law at 1 kHz instead of its 100 Hz.
    const std::vector<std::string> set = {"control_period=0.001"};
    const double period = 0.001;
    const int steps = 10000;

    Plant plant;
    TddobEffortController controller;
    if (controller.on_configure(scene, set) != CallbackReturn::SUCCESS) return 1;
    controller.assign_interfaces({{&plant.q}}, {{&plant.qd}}, {{&plant.qdd}}, {{&plant.effort}});
    if (controller.on_activate() != CallbackReturn::SUCCESS) return 1;

    std::FILE* trace = trace_path ? std::fopen(trace_path, "w") : nullptr;
    if (trace_path && !trace) {
        std::perror(trace_path);
        return 1;
    }
    if (trace) {
        std::fprintf(trace, "# tddob C ABI trace (written by effort_controller.cpp): a scene, then per sample\n");
        std::fprintf(trace, "scene %s\nset %s\njoints 1\n", scene.c_str(), set[0].c_str());
    }
    double worst = 0.0, estimate_error = 0.0;
    for (int k = 0; k < steps; k++) {
        const double t = k * period;
        const double q = plant.q, qd = plant.qd, qdd = plant.qdd;
        if (controller.update(Time{t}, Duration{period}) != return_type::OK) {
            std::fprintf(stderr, "update failed at t = %g s: %s\n", t, tddob_last_error());
            return 1;
        }
        if (trace) {
            std::fprintf(trace, "sample %d\nq %a\nqd %a\nqdd %a\ntau %a\ntau_ext %a\n", k, q, qd, qdd,
                         controller.torque()[0], controller.external_torque()[0]);
        }
        // The DOB switches on at 5 s (the scene's switch_on_time); judge the last 3 s.
        if (t >= 7.0) {
            worst = std::fmax(worst, std::fabs(1.0 - q));
            estimate_error = std::fmax(estimate_error,
                                       std::fabs(controller.external_torque()[0] - Plant::disturbance(t)));
        }
        plant.write(t, period);
    }
    if (trace) std::fclose(trace);
    std::printf("effort_controller: %d cycles of update() at 1 kHz on %s, tddob %s\n", steps,
                scene.c_str(), tddob_version());
    std::printf("  DOB on, t >= 7 s: max |e| = %.3e m, max |tau_ext^ - d| = %.3e N\n", worst,
                estimate_error);
    // The TD-DOB holds the step reference within 1 mm against the sine. The estimator is
    // K/(s + K), K = 50 rad/s: on the 0.5 N sine at w = 2*pi*0.2 rad/s it errs by
    // 0.5*w/sqrt(w^2 + K^2) = 1.256e-2 N in steady state, and exactly on the step.
    return worst < 1e-3 && estimate_error < 1.3e-2 ? 0 : 1;
}
