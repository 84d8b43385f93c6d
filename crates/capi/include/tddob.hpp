// tddob.hpp: an RAII wrapper of the C ABI in tddob.h for C++17 (header only, hand-written).
//
// Construction throws tddob::Error (it allocates and may read files: do it before the loop).
// The calls of the loop, step() and update(), are noexcept and return the tddob_status: no
// exception, allocation, lock or system call on the real-time path. Units are SI (see tddob.h).
#ifndef TDDOB_HPP
#define TDDOB_HPP

#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "tddob.h"

namespace tddob {

// A failed construction: the status and the library's message.
class Error : public std::runtime_error {
public:
    Error(tddob_status status, const std::string& what)
        : std::runtime_error(what + ": " + tddob_last_error()), status_(status) {}
    tddob_status status() const noexcept { return status_; }

private:
    tddob_status status_;
};

namespace detail {
inline void check(tddob_status status, const char* what) {
    if (status != TDDOB_OK) throw Error(status, what);
}

inline std::vector<const char*> c_strings(const std::vector<std::string>& set) {
    std::vector<const char*> out;
    out.reserve(set.size());
    for (const auto& s : set) out.push_back(s.c_str());
    return out;
}

struct ControllerFree {
    void operator()(tddob_controller* c) const noexcept { tddob_controller_free(c); }
};
struct EstimatorFree {
    void operator()(tddob_estimator* e) const noexcept { tddob_estimator_free(e); }
};
}  // namespace detail

// The control law (PD + TD-DOB + torque limit); move-only, freed with its owner.
class Controller {
public:
    explicit Controller(const tddob_controller_params& params) {
        tddob_controller* c = nullptr;
        detail::check(tddob_controller_new(&params, &c), "tddob_controller_new");
        c_.reset(c);
        joints_ = tddob_controller_joints(c);
    }

    // The controller of a scene file, with `set` overrides ("key=value", as tddob run --set).
    static Controller from_scene(const std::string& path, const std::vector<std::string>& set = {}) {
        auto strings = detail::c_strings(set);
        tddob_controller* c = nullptr;
        detail::check(tddob_controller_from_scene(path.c_str(), strings.data(), strings.size(), &c),
                      "tddob_controller_from_scene");
        return Controller(c);
    }

    // One sample (see tddob_controller_step); arrays of joints() values, NULL where allowed.
    tddob_status step(const double* q, const double* qd, const double* qdd, const double* q_ref,
                      const double* qd_ref, const double* qdd_ref, double* tau_out) noexcept {
        return tddob_controller_step(c_.get(), joints_, q, qd, qdd, q_ref, qd_ref, qdd_ref, tau_out);
    }

    // step() with a feedforward torque and the measured tau_ext (td-ideal), NULL for none.
    tddob_status step_ext(const double* q, const double* qd, const double* qdd, const double* q_ref,
                          const double* qd_ref, const double* qdd_ref, const double* feedforward,
                          const double* tau_ext, double* tau_out) noexcept {
        return tddob_controller_step_ext(c_.get(), joints_, q, qd, qdd, q_ref, qd_ref, qdd_ref,
                                         feedforward, tau_ext, tau_out);
    }

    tddob_status last(tddob_joint_command* out) const noexcept {
        return tddob_controller_last(c_.get(), joints_, out);
    }
    tddob_status reset() noexcept { return tddob_controller_reset(c_.get()); }
    std::size_t joints() const noexcept { return joints_; }
    double period() const noexcept { return tddob_controller_period(c_.get()); }

private:
    explicit Controller(tddob_controller* c) : c_(c) { joints_ = tddob_controller_joints(c); }
    std::unique_ptr<tddob_controller, detail::ControllerFree> c_;
    std::size_t joints_ = 0;
};

// The external-torque estimator; move-only, freed with its owner.
class Estimator {
public:
    explicit Estimator(const tddob_estimator_params& params) {
        tddob_estimator* e = nullptr;
        detail::check(tddob_estimator_new(&params, &e), "tddob_estimator_new");
        e_.reset(e);
        joints_ = tddob_estimator_joints(e);
    }

    static Estimator from_scene(const std::string& path, const std::vector<std::string>& set = {}) {
        auto strings = detail::c_strings(set);
        tddob_estimator* e = nullptr;
        detail::check(tddob_estimator_from_scene(path.c_str(), strings.data(), strings.size(), &e),
                      "tddob_estimator_from_scene");
        return Estimator(e);
    }

    // One sample (see tddob_estimator_update).
    tddob_status update(const double* q, const double* qd, const double* tau,
                        double* tau_ext_out) noexcept {
        return tddob_estimator_update(e_.get(), joints_, q, qd, tau, tau_ext_out);
    }

    bool detected() const noexcept { return tddob_estimator_detected(e_.get()); }
    tddob_status reset() noexcept { return tddob_estimator_reset(e_.get()); }
    std::size_t joints() const noexcept { return joints_; }

private:
    explicit Estimator(tddob_estimator* e) : e_(e), joints_(tddob_estimator_joints(e)) {}
    std::unique_ptr<tddob_estimator, detail::EstimatorFree> e_;
    std::size_t joints_ = 0;
};

}  // namespace tddob

#endif  // TDDOB_HPP
