/* Compiled per-control-period kernels of the simulated user's physiology and the device's sensors.
 *
 * Each kernel does the arithmetic of one NumPy reference in olive_bench/sim/physiology.py,
 * sensors.py or simulator.py, or olive_bench/envs/hip_exo.py, in the same order of operations, so
 * that on a machine whose NumPy sums as the comments say the two give the same bits (tests/
 * test_kernels.py checks agreement to 1e-12 relative; benchmarks/kernel_exactness.py counts exact
 * matches). Why: the per-period Python work on small arrays cost more than the physics
 * (README, "Speed").
 *
 * Orders of operations reproduced (NumPy 2.x):
 *   - a reduction over a leading axis adds the rows one after another, starting from the first row,
 *     where that axis is not the contiguous one (else it is a reduction over contiguous elements);
 *   - a reduction over contiguous elements uses NumPy's pairwise summation (eight partial sums for 8 to
 *     128 elements), see pairwise_sum below;
 *   - einsum("...k,...k->...") over k = 3 adds (p0 + p2) + p1 where k is contiguous, (p0 + p1) + p2 where
 *     it is not;
 *   - einsum("ns,ns->s") adds the products one after another, starting from 0, and einsum("ij,ij->")
 *     over rows of three adds each row's (p0 + p2) + p1 to a sum started at 0, row after row;
 *   - a dot product of three elements adds (p0 + p1) + p2;
 *   - a small matrix product (OpenBLAS dgemm) accumulates fused multiply-adds, k ascending, from 0.
 * The build passes -ffp-contract=off, so the compiler fuses no other multiply-add.
 *
 * Arrays come in as float64 (any strides): exact NumPy arrays read from their fields where the build
 * had NumPy's headers, anything else through the buffer protocol (take_format). Outputs are written
 * into arrays the caller allocates. Shapes are checked, and a wrong one raises ValueError naming it.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <string.h>
#ifdef OLIVE_BENCH_NUMPY_HEADERS
#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <numpy/arrayobject.h>
#endif

/* ------------------------------------------------------------------ buffers */

typedef struct {
    Py_buffer view;
    int held;
} Arr;

static void release(Arr *arrays, int count) {
    for (int i = 0; i < count; i++) {
        if (arrays[i].held) {
            PyBuffer_Release(&arrays[i].view);
            arrays[i].held = 0;
        }
    }
}

/* Take a buffer of `ndim` dimensions of items of struct format `fmt` ("d": float64, "f": float32)
 * through the buffer protocol, which holds it (an exporter may not resize or free it) until released;
 * shape[i] < 0 accepts any length. */
static int take_buffer(PyObject *obj, Arr *arr, int ndim, const Py_ssize_t *shape, int writable, const char *name,
                       const char *fmt) {
    const char *kind = fmt[0] == 'd' ? "float64" : "float32";
    Py_ssize_t itemsize = fmt[0] == 'd' ? 8 : 4;
    int flags = PyBUF_STRIDES | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(obj, &arr->view, flags) != 0) {
        PyErr_Format(PyExc_TypeError, "%s must be a%s %s array", name, writable ? " writable" : "", kind);
        return -1;
    }
    arr->held = 1;
    const char *f = arr->view.format;
    if (f != NULL && (f[0] == '<' || f[0] == '=' || f[0] == '@')) {
        f++;
    }
    if (f == NULL || strcmp(f, fmt) != 0 || arr->view.itemsize != itemsize) {
        PyErr_Format(PyExc_TypeError, "%s must be a %s array (got format %s)", name, kind,
                     arr->view.format ? arr->view.format : "?");
        return -1;
    }
    int shape_ok = arr->view.ndim == ndim;
    for (int i = 0; shape_ok && i < ndim; i++) {
        shape_ok = shape[i] < 0 || arr->view.shape[i] == shape[i];
    }
    if (!shape_ok) {
        char want[96] = "(", got[96] = "(";
        for (int i = 0; i < ndim; i++) {
            char part[24];
            if (shape[i] < 0) {
                snprintf(part, sizeof part, "%sn", i ? ", " : "");
            } else {
                snprintf(part, sizeof part, "%s%zd", i ? ", " : "", shape[i]);
            }
            strncat(want, part, sizeof want - strlen(want) - 1);
        }
        for (int i = 0; i < arr->view.ndim; i++) {
            char part[24];
            snprintf(part, sizeof part, "%s%zd", i ? ", " : "", arr->view.shape[i]);
            strncat(got, part, sizeof got - strlen(got) - 1);
        }
        PyErr_Format(PyExc_ValueError, "%s must have shape %s); got shape %s)", name, want, got);
        return -1;
    }
    return 0;
}

#ifdef OLIVE_BENCH_NUMPY_HEADERS
/* Whether NumPy's C API was imported (the module's init): without it, every array goes through the
 * buffer protocol. */
static int numpy_api = 0;
#endif

/* As take_buffer, for a call that holds the GIL throughout (so no other thread can resize the array
 * while it is read): an exact NumPy array of the wanted type, byte order, dimensions and shape
 * (writable where asked) is read from its fields, without the buffer protocol's cost (NumPy builds and
 * compares its format string at every export: ~900 instructions an array); anything else, and every
 * error, goes through take_buffer. */
static int take_format(PyObject *obj, Arr *arr, int ndim, const Py_ssize_t *shape, int writable, const char *name,
                       const char *fmt) {
#ifdef OLIVE_BENCH_NUMPY_HEADERS
    if (numpy_api && PyArray_CheckExact(obj)) {
        PyArrayObject *a = (PyArrayObject *)obj;
        int ok = PyArray_TYPE(a) == (fmt[0] == 'd' ? NPY_DOUBLE : NPY_FLOAT) && PyArray_ISNOTSWAPPED(a)
                 && (!writable || PyArray_ISWRITEABLE(a)) && PyArray_NDIM(a) == ndim;
        for (int i = 0; ok && i < ndim; i++) {
            ok = shape[i] < 0 || PyArray_DIM(a, i) == shape[i];
        }
        if (ok) {
            memset(&arr->view, 0, sizeof arr->view);
            arr->view.buf = PyArray_DATA(a);
            arr->view.itemsize = (Py_ssize_t)PyArray_ITEMSIZE(a);
            arr->view.ndim = ndim;
            arr->view.shape = (Py_ssize_t *)PyArray_DIMS(a);
            arr->view.strides = (Py_ssize_t *)PyArray_STRIDES(a);
            arr->view.readonly = !PyArray_ISWRITEABLE(a);
            arr->held = 0;  /* nothing to release */
            return 0;
        }
    }
#endif
    return take_buffer(obj, arr, ndim, shape, writable, name, fmt);
}

static int take(PyObject *obj, Arr *arr, int ndim, const Py_ssize_t *shape, int writable, const char *name) {
    return take_format(obj, arr, ndim, shape, writable, name, "d");
}

#define PTR(a) ((char *)(a).view.buf)
#define S(a, d) ((a).view.strides[d])
#define AT1(a, i) (*(double *)(PTR(a) + (i) * S(a, 0)))
#define AT2(a, i, j) (*(double *)(PTR(a) + (i) * S(a, 0) + (j) * S(a, 1)))
#define AT3(a, i, j, k) (*(double *)(PTR(a) + (i) * S(a, 0) + (j) * S(a, 1) + (k) * S(a, 2)))

static int check_nargs(Py_ssize_t nargs, Py_ssize_t want, const char *fn) {
    if (nargs != want) {
        PyErr_Format(PyExc_TypeError, "%s takes %zd arguments (%zd given)", fn, want, nargs);
        return -1;
    }
    return 0;
}

/* out[k] = float(items[k]) for k < n; -1 with the conversion's error where one is no number. */
static int as_doubles(PyObject *const *items, Py_ssize_t n, double *out) {
    for (Py_ssize_t k = 0; k < n; k++) {
        out[k] = PyFloat_AsDouble(items[k]);
        if (out[k] == -1.0 && PyErr_Occurred()) {
            return -1;
        }
    }
    return 0;
}

/* The address that the int `obj` holds; NULL with ValueError(message) where it is zero, or with the
 * conversion's error where `obj` is no int. */
static void *nonzero_address(PyObject *obj, const char *message) {
    void *address = PyLong_AsVoidPtr(obj);
    if (address == NULL && !PyErr_Occurred()) {
        PyErr_SetString(PyExc_ValueError, message);
    }
    return address;
}

/* NumPy's pairwise summation of n contiguous values (numpy/_core/src/umath/loops_utils.h.src). */
static double pairwise_sum(const double *a, Py_ssize_t n) {
    if (n < 8) {
        double res = -0.0;
        for (Py_ssize_t i = 0; i < n; i++) {
            res += a[i];
        }
        return res;
    }
    if (n <= 128) {
        double r[8];
        for (int j = 0; j < 8; j++) {
            r[j] = a[j];
        }
        Py_ssize_t i;
        for (i = 8; i < n - (n % 8); i += 8) {
            for (int j = 0; j < 8; j++) {
                r[j] += a[i + j];
            }
        }
        double res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
        for (; i < n; i++) {
            res += a[i];
        }
        return res;
    }
    Py_ssize_t n2 = n / 2;
    n2 -= n2 % 8;
    return pairwise_sum(a, n2) + pairwise_sum(a + n2, n - n2);
}

/* ------------------------------------------------------------------ physiology */

/* effort(tau, tau_servo, omega, capacity_flexing, capacity_extending, fatigue, muscle_kg,
 *        inv_eta_positive, capacity_share, cocontraction_gain, max_activation, mean_net, mean_cc)
 *   -> (cubes @ muscle_kg, positive power / eta+, summed negative power, side 0 mean, side 1 mean,
 *       summed power)
 *
 * tau, tau_servo, omega: (n, 2, 3) Nm, Nm, rad/s; capacities (2, 3) Nm; fatigue (2,); muscle_kg and
 * inv_eta_positive (3,); mean_net and mean_cc (2, 3) outputs (mean agonist and co-contraction
 * activation). The reference is EffortModel.step in physiology.py. */
static PyObject *effort(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (check_nargs(nargs, 13, "effort") != 0) {
        return NULL;
    }
    Arr a[10];
    memset(a, 0, sizeof a);
    const Py_ssize_t s_n23[3] = {-1, 2, 3}, s_23[2] = {2, 3}, s_2[1] = {2}, s_3[1] = {3};
    double share = PyFloat_AsDouble(args[8]);
    double gain = PyFloat_AsDouble(args[9]);
    double cap = PyFloat_AsDouble(args[10]);
    if (PyErr_Occurred()) {
        return NULL;
    }
    if (take(args[0], &a[0], 3, s_n23, 0, "tau") || take(args[1], &a[1], 3, s_n23, 0, "tau_servo")
        || take(args[2], &a[2], 3, s_n23, 0, "omega") || take(args[3], &a[3], 2, s_23, 0, "capacity_flexing")
        || take(args[4], &a[4], 2, s_23, 0, "capacity_extending") || take(args[5], &a[5], 1, s_2, 0, "fatigue")
        || take(args[6], &a[6], 1, s_3, 0, "muscle_kg") || take(args[7], &a[7], 1, s_3, 0, "inv_eta_positive")
        || take(args[11], &a[8], 2, s_23, 1, "mean_net") || take(args[12], &a[9], 2, s_23, 1, "mean_cc")) {
        release(a, 10);
        return NULL;
    }
    Py_ssize_t n = a[0].view.shape[0];
    if (a[1].view.shape[0] != n || a[2].view.shape[0] != n || n < 1 || n > 64) {
        release(a, 10);
        PyErr_Format(PyExc_ValueError, "tau, tau_servo and omega must have the same 1 to 64 rows");
        return NULL;
    }
    double inv_flex[2][3], inv_ext[2][3], cc[2][3];
    for (int s = 0; s < 2; s++) {
        double keep = 1.0 - share * AT1(a[5], s);
        for (int j = 0; j < 3; j++) {
            inv_flex[s][j] = 1.0 / (AT2(a[3], s, j) * keep);
            inv_ext[s][j] = 1.0 / (AT2(a[4], s, j) * keep);
            cc[s][j] = (gain * 0.5) * (inv_flex[s][j] + inv_ext[s][j]);
        }
    }
    double cubes[3], pos[3], sum_a[2][3], sum_net[2][3];
    double negative_terms[64 * 6], power_terms[64 * 6];
    for (Py_ssize_t i = 0; i < n; i++) {
        for (int s = 0; s < 2; s++) {
            for (int j = 0; j < 3; j++) {
                double t = AT3(a[0], i, s, j), ts = AT3(a[1], i, s, j), w = AT3(a[2], i, s, j);
                double net = fabs(t) * (t > 0.0 ? inv_flex[s][j] : inv_ext[s][j]);
                double act = fabs(ts) * cc[s][j];
                act += net;
                if (act > cap) { /* np.minimum(a, cap): a NaN stays NaN */
                    act = cap;
                }
                double cube = act * act * act;
                double p = t * w;
                /* np.maximum(p, 0.0) and np.minimum(p, 0.0), NaN propagating as in NumPy */
                double p_pos = (p >= 0.0 || isnan(p)) ? p : 0.0;
                double p_neg = (p <= 0.0 || isnan(p)) ? p : 0.0;
                negative_terms[(i * 2 + s) * 3 + j] = p_neg;
                power_terms[(i * 2 + s) * 3 + j] = p;
                if (i == 0 && s == 0) {
                    cubes[j] = cube;
                    pos[j] = p_pos;
                } else {
                    cubes[j] += cube;
                    pos[j] += p_pos;
                }
                if (i == 0) {
                    sum_a[s][j] = act;
                    sum_net[s][j] = net;
                } else {
                    sum_a[s][j] += act;
                    sum_net[s][j] += net;
                }
            }
        }
    }
    double heat_dot = (cubes[0] * AT1(a[6], 0) + cubes[1] * AT1(a[6], 1)) + cubes[2] * AT1(a[6], 2);
    double positive = (pos[0] * AT1(a[7], 0) + pos[1] * AT1(a[7], 1)) + pos[2] * AT1(a[7], 2);
    double negative = pairwise_sum(negative_terms, n * 6);
    double net = pairwise_sum(power_terms, n * 6); /* np.add.reduce(tau * omega, axis=None) */
    double side[2];
    for (int s = 0; s < 2; s++) {
        double m[3];
        for (int j = 0; j < 3; j++) {
            m[j] = sum_a[s][j] / (double)n;
            double net = sum_net[s][j] / (double)n;
            AT2(a[8], s, j) = net;
            AT2(a[9], s, j) = m[j] - net;
        }
        side[s] = ((m[0] + m[1]) + m[2]) / 3;
    }
    release(a, 10);
    return Py_BuildValue("(dddddd)", heat_dot, positive, negative, side[0], side[1], net);
}

/* ------------------------------------------------------------------ sensors */

/* The first-order fused multiply-add chain of a small matrix product, k ascending, from 0. */
static double fma_row(const double *x, const Arr *m, int j, int k_count) {
    double acc = 0.0;
    for (int k = 0; k < k_count; k++) {
        acc = fma(x[k], AT2(*m, k, j), acc);
    }
    return acc;
}

/* emg_excitation(a_net, a_cc, tau_mean, mix_agonist_t, mix_cocontraction_t, out)
 *
 * a_net, a_cc, tau_mean: (2, 3) joint activations and mean torques (Nm); mix_agonist_t (4, 4) and
 * mix_cocontraction_t (2, 4) the muscle mixes, transposed; out (8,) the excitations on [0, 1].
 * The reference is EmgSynthesizer.excitation in sensors.py. */
static PyObject *emg_excitation(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (check_nargs(nargs, 6, "emg_excitation") != 0) {
        return NULL;
    }
    Arr a[6];
    memset(a, 0, sizeof a);
    const Py_ssize_t s_23[2] = {2, 3}, s_44[2] = {4, 4}, s_24[2] = {2, 4}, s_8[1] = {8};
    if (take(args[0], &a[0], 2, s_23, 0, "a_net") || take(args[1], &a[1], 2, s_23, 0, "a_cc")
        || take(args[2], &a[2], 2, s_23, 0, "tau_mean") || take(args[3], &a[3], 2, s_44, 0, "mix_agonist_t")
        || take(args[4], &a[4], 2, s_24, 0, "mix_cocontraction_t") || take(args[5], &a[5], 1, s_8, 1, "out")) {
        release(a, 6);
        return NULL;
    }
    for (int s = 0; s < 2; s++) {
        double a_hip = AT2(a[0], s, 0), a_knee = AT2(a[0], s, 1);
        double hip_flexing = AT2(a[2], s, 0) > 0.0 ? 1.0 : 0.0;
        double knee_flexing = AT2(a[2], s, 1) > 0.0 ? 1.0 : 0.0;
        /* [hip extension, hip flexion, knee extension, knee flexion] agonist activations */
        double agonist[4] = {a_hip * (1.0 - hip_flexing), a_hip * hip_flexing,
                             a_knee * (1.0 - knee_flexing), a_knee * knee_flexing};
        double cocontraction[2] = {AT2(a[1], s, 0), AT2(a[1], s, 1)};
        for (int j = 0; j < 4; j++) {
            double u = fma_row(agonist, &a[3], j, 4) + fma_row(cocontraction, &a[4], j, 2);
            if (0.0 > u) { /* Python's min(max(u, 0.0), 1.0): a NaN stays NaN */
                u = 0.0;
            }
            if (1.0 < u) {
                u = 1.0;
            }
            AT1(a[5], s * 4 + j) = u;
        }
    }
    release(a, 6);
    Py_RETURN_NONE;
}

/* emg_step(excitation, delay, activation, drift, noise, gain, fatigue, z, constants, out)
 *
 * One control period of the EMG envelope. excitation (8,) enters the delay line delay (d, 8), whose
 * oldest row drives the activation dynamics; activation, drift and noise (8,) are the state, updated
 * in place; gain (8,) the electrode gains; fatigue (2,); z (24,) standard normal draws (drift,
 * envelope noise, noise floor); constants (9,): dt (s), tau_act (s), tau_deact (s), drift step,
 * noise filter gain k, noise kick, noise gain, floor (MVC) and fatigue gain. out (8,)
 * the envelope (MVC). The reference is EmgSynthesizer.step in sensors.py. */
static PyObject *emg_step(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (check_nargs(nargs, 10, "emg_step") != 0) {
        return NULL;
    }
    Arr a[10];
    memset(a, 0, sizeof a);
    const Py_ssize_t s_8[1] = {8}, s_d8[2] = {-1, 8}, s_2[1] = {2}, s_24[1] = {24}, s_9[1] = {9};
    if (take(args[0], &a[0], 1, s_8, 0, "excitation") || take(args[1], &a[1], 2, s_d8, 1, "delay")
        || take(args[2], &a[2], 1, s_8, 1, "activation") || take(args[3], &a[3], 1, s_8, 1, "drift")
        || take(args[4], &a[4], 1, s_8, 1, "noise") || take(args[5], &a[5], 1, s_8, 0, "gain")
        || take(args[6], &a[6], 1, s_2, 0, "fatigue") || take(args[7], &a[7], 1, s_24, 0, "z")
        || take(args[8], &a[8], 1, s_9, 0, "constants") || take(args[9], &a[9], 1, s_8, 1, "out")) {
        release(a, 10);
        return NULL;
    }
    Py_ssize_t depth = a[1].view.shape[0];
    if (depth < 1) {
        release(a, 10);
        PyErr_SetString(PyExc_ValueError, "delay must have at least one row");
        return NULL;
    }
    double dt = AT1(a[8], 0), tau_act = AT1(a[8], 1), tau_deact = AT1(a[8], 2), drift_step = AT1(a[8], 3);
    double k = AT1(a[8], 4), kick = AT1(a[8], 5), noise_gain = AT1(a[8], 6), floor_mvc = AT1(a[8], 7);
    double fatigue_gain = AT1(a[8], 8);
    double fat_gain[2] = {1.0 + fatigue_gain * AT1(a[6], 0), 1.0 + fatigue_gain * AT1(a[6], 1)};
    for (int i = 0; i < 8; i++) {
        double delayed = AT2(a[1], 0, i);
        for (Py_ssize_t r = 0; r + 1 < depth; r++) {
            AT2(a[1], r, i) = AT2(a[1], r + 1, i);
        }
        AT2(a[1], depth - 1, i) = AT1(a[0], i);
        /* first-order activation dynamics, faster rising than falling, both slower at high activation */
        double ai = AT1(a[2], i);
        double scale = 0.5 + 1.5 * ai;
        double tau = delayed > ai ? tau_act * scale : tau_deact / scale;
        double decay = exp(-dt / tau);
        ai = ai + (delayed - ai) * (1.0 - decay);
        AT1(a[2], i) = ai;
        double drift = AT1(a[3], i) + AT1(a[7], i) * drift_step;
        AT1(a[3], i) = drift;
        double x = AT1(a[4], i);
        double noise = x + k * (AT1(a[7], 8 + i) * kick - x);
        AT1(a[4], i) = noise;
        double amp = ai * AT1(a[5], i) * (1.0 + drift) * fat_gain[i / 4];
        double noisy = amp * (1.0 + noise_gain * noise);
        if (0.0 > noisy) { /* Python's max(noisy, 0.0) */
            noisy = 0.0;
        }
        AT1(a[9], i) = noisy + floor_mvc * fabs(AT1(a[7], 16 + i));
    }
    release(a, 10);
    Py_RETURN_NONE;
}

/* vibration(strut_force, prev_magnitude, z, noise_n, rms_out, magnitude_out)
 *
 * strut_force (n, 2, 3) N over one control period; prev_magnitude (2,) the magnitudes (N) at the last
 * sample of the previous period; z (2,) standard normal draws; noise_n the noise scale (N). Writes
 * the (2,) RMS of the first difference of the force magnitude plus noise (N), and the (2,)
 * magnitudes at this period's last sample. The reference is DeviceSensors.vibration in sensors.py. */
static PyObject *vibration(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (check_nargs(nargs, 6, "vibration") != 0) {
        return NULL;
    }
    double noise_n = PyFloat_AsDouble(args[3]);
    if (PyErr_Occurred()) {
        return NULL;
    }
    Arr a[5];
    memset(a, 0, sizeof a);
    const Py_ssize_t s_n23[3] = {-1, 2, 3}, s_2[1] = {2};
    if (take(args[0], &a[0], 3, s_n23, 0, "strut_force") || take(args[1], &a[1], 1, s_2, 0, "prev_magnitude")
        || take(args[2], &a[2], 1, s_2, 0, "z") || take(args[4], &a[3], 1, s_2, 1, "rms_out")
        || take(args[5], &a[4], 1, s_2, 1, "magnitude_out")) {
        release(a, 5);
        return NULL;
    }
    Py_ssize_t n = a[0].view.shape[0];
    for (int s = 0; s < 2; s++) {
        double prev = AT1(a[1], s), sum_sq = 0.0;
        for (Py_ssize_t i = 0; i < n; i++) {
            double f0 = AT3(a[0], i, s, 0), f1 = AT3(a[0], i, s, 1), f2 = AT3(a[0], i, s, 2);
            double mag = sqrt((f0 * f0 + f2 * f2) + f1 * f1);
            double d = mag - prev;
            sum_sq += d * d;
            prev = mag;
        }
        AT1(a[3], s) = sqrt(sum_sq / (double)n) + fabs(AT1(a[2], s)) * noise_n;
        AT1(a[4], s) = prev;
    }
    release(a, 5);
    Py_RETURN_NONE;
}

/* imu_statistics(imu) -> (mean forward acceleration, accelerometer-magnitude variance)
 *
 * imu (n, 12) samples: left accelerometer xyz, left gyroscope xyz, right accelerometer, right gyroscope
 * (m/s^2, rad/s). Returns the mean forward (x) acceleration of both thighs (m/s^2) and the variance
 * over the samples of each thigh's accelerometer magnitude, averaged over both ((m/s^2)^2). The
 * references are _forward_acceleration and _acceleration_variance in envs/hip_exo.py. */
static PyObject *imu_statistics(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (check_nargs(nargs, 1, "imu_statistics") != 0) {
        return NULL;
    }
    Arr a[1];
    memset(a, 0, sizeof a);
    const Py_ssize_t s_n12[2] = {-1, 12};
    if (take(args[0], &a[0], 2, s_n12, 0, "imu")) {
        release(a, 1);
        return NULL;
    }
    Py_ssize_t n = a[0].view.shape[0];
    if (n < 1 || n > 64) {
        release(a, 1);
        PyErr_SetString(PyExc_ValueError, "imu must have 1 to 64 rows");
        return NULL;
    }
    /* the references index columns out of imu (imu[:, cols]), which NumPy returns in Fortran order: it
     * then sums each column's samples pairwise, and both columns of the forward accelerations as one
     * run, left then right */
    double forward[128], mag[2][64], dev[64], mean[2], var[2];
    for (int s = 0; s < 2; s++) {
        int c = 6 * s;
        for (Py_ssize_t i = 0; i < n; i++) {
            double x = AT2(a[0], i, c), y = AT2(a[0], i, c + 1), z = AT2(a[0], i, c + 2);
            forward[s * n + i] = x;
            mag[s][i] = sqrt((x * x + y * y) + z * z);
        }
        mean[s] = pairwise_sum(mag[s], n) / (double)n;
        for (Py_ssize_t i = 0; i < n; i++) {
            double d = mag[s][i] - mean[s];
            dev[i] = d * d;
        }
        var[s] = pairwise_sum(dev, n) / (double)n;
    }
    double forward_mean = pairwise_sum(forward, n * 2) / (double)(n * 2);
    release(a, 1);
    return Py_BuildValue("(dd)", forward_mean, (var[0] + var[1]) / 2);
}

/* ------------------------------------------------------------------ the period's samples */

static long take_index(PyObject *obj, const char *name, long limit) {
    long v = PyLong_AsLong(obj);
    if (v == -1 && PyErr_Occurred()) {
        return -1;
    }
    if (v < 0 || v >= limit) {
        PyErr_Format(PyExc_ValueError, "%s must be a column index in [0, %ld); got %ld", name, limit, v);
        return -1;
    }
    return v;
}

/* period_summary(buf, servo, ff, guide, root_v, com_vel, timestep, jerk_scale, tau, mean, acc, jerk)
 *   -> guide power (W)
 *
 * buf (n, m) the period's sensor samples; servo, ff, guide, root_v, com_vel the first columns of the
 * servo torques (6), feedforward torques (6), guide forces (3), root velocities (3) and CoM velocity
 * (3); timestep (s) and jerk_scale = (n - 2) timestep^2 (s^2).
 * Writes tau (n, 2, 3) = servo torques + feedforward torques (Nm), mean (m,) the period means, acc (3,) the CoM
 * acceleration at the period's end (m/s^2) and jerk (3,) its mean jerk (m/s^3). Returns the mean
 * guide power (W). The reference is _period_summary_reference in simulator.py. */
static PyObject *period_summary(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (check_nargs(nargs, 12, "period_summary") != 0) {
        return NULL;
    }
    Arr a[6];
    memset(a, 0, sizeof a);
    const Py_ssize_t s_nm[2] = {-1, -1}, s_n23[3] = {-1, 2, 3}, s_m[1] = {-1}, s_3[1] = {3};
    if (take(args[0], &a[0], 2, s_nm, 0, "buf") || take(args[8], &a[2], 3, s_n23, 1, "tau")
        || take(args[9], &a[3], 1, s_m, 1, "mean") || take(args[10], &a[4], 1, s_3, 1, "acc")
        || take(args[11], &a[5], 1, s_3, 1, "jerk")) {
        release(a, 6);
        return NULL;
    }
    Py_ssize_t n = a[0].view.shape[0], m = a[0].view.shape[1];
    long servo = take_index(args[1], "servo", (long)m - 5);
    long ff = servo < 0 ? -1 : take_index(args[2], "ff", (long)m - 5);
    long guide = ff < 0 ? -1 : take_index(args[3], "guide", (long)m - 2);
    long root_v = guide < 0 ? -1 : take_index(args[4], "root_v", (long)m - 2);
    long com_vel = root_v < 0 ? -1 : take_index(args[5], "com_vel", (long)m - 2);
    double timestep = com_vel < 0 ? 0.0 : PyFloat_AsDouble(args[6]);
    double jerk_scale = com_vel < 0 ? 0.0 : PyFloat_AsDouble(args[7]);
    if (PyErr_Occurred()) {
        release(a, 6);
        return NULL;
    }
    if (n < 3 || a[2].view.shape[0] != n || a[3].view.shape[0] != m) {
        release(a, 6);
        PyErr_SetString(PyExc_ValueError, "buf needs at least 3 rows, tau as many rows and mean one value per column");
        return NULL;
    }
    double power = 0.0;
    for (Py_ssize_t i = 0; i < n; i++) {
        for (int s = 0; s < 2; s++) {
            for (int j = 0; j < 3; j++) {
                AT3(a[2], i, s, j) = AT2(a[0], i, servo + 3 * s + j) + AT2(a[0], i, ff + 3 * s + j);
            }
        }
        for (Py_ssize_t c = 0; c < m; c++) {
            AT1(a[3], c) = i == 0 ? AT2(a[0], 0, c) : AT1(a[3], c) + AT2(a[0], i, c);
        }
        double p0 = AT2(a[0], i, guide) * AT2(a[0], i, root_v);
        double p1 = AT2(a[0], i, guide + 1) * AT2(a[0], i, root_v + 1);
        double p2 = AT2(a[0], i, guide + 2) * AT2(a[0], i, root_v + 2);
        power += (p0 + p2) + p1;
    }
    for (Py_ssize_t c = 0; c < m; c++) {
        AT1(a[3], c) /= (double)n;
    }
    for (int k = 0; k < 3; k++) {
        double v0 = AT2(a[0], 0, com_vel + k), v1 = AT2(a[0], 1, com_vel + k);
        double v_2 = AT2(a[0], n - 2, com_vel + k), v_1 = AT2(a[0], n - 1, com_vel + k);
        AT1(a[4], k) = (v_1 - v_2) / timestep;
        AT1(a[5], k) = (v_1 - v_2 - v1 + v0) / jerk_scale;
    }
    release(a, 6);
    return PyFloat_FromDouble(power / (double)n);
}

/* device_samples(buf, imu, q_left, q_right, dq_left, dq_right, bias, noise_sd, z, resolution,
 *                velocity_noise, imu_out, angle_out, velocity_out)
 *
 * The device's IMU and encoder readings of one period. buf (n, m) the sensor samples; imu the first
 * of the 12 true IMU columns; q_left ... dq_right the hip angle and velocity columns; bias and
 * noise_sd (12,); z (n * 12 + 2,) standard normal draws (the IMU's, then the two encoder velocity
 * draws); resolution (rad) the encoder step; velocity_noise (rad/s). Writes imu_out (n, 12), and the
 * last sample's quantised angles angle_out (2,) and noisy velocities velocity_out (2,). The reference
 * is DeviceSensors._read_reference in sensors.py. */
static PyObject *device_samples(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (check_nargs(nargs, 14, "device_samples") != 0) {
        return NULL;
    }
    Arr a[7];
    memset(a, 0, sizeof a);
    const Py_ssize_t s_nm[2] = {-1, -1}, s_12[1] = {12}, s_z[1] = {-1}, s_n12[2] = {-1, 12}, s_2[1] = {2};
    if (take(args[0], &a[0], 2, s_nm, 0, "buf") || take(args[6], &a[1], 1, s_12, 0, "bias")
        || take(args[7], &a[2], 1, s_12, 0, "noise_sd") || take(args[8], &a[3], 1, s_z, 0, "z")
        || take(args[11], &a[4], 2, s_n12, 1, "imu_out") || take(args[12], &a[5], 1, s_2, 1, "angle_out")
        || take(args[13], &a[6], 1, s_2, 1, "velocity_out")) {
        release(a, 7);
        return NULL;
    }
    Py_ssize_t n = a[0].view.shape[0], m = a[0].view.shape[1];
    long imu = take_index(args[1], "imu", (long)m - 11);
    long cols[4] = {-1, -1, -1, -1};
    const char *names[4] = {"q_left", "q_right", "dq_left", "dq_right"};
    for (int i = 0; i < 4 && !PyErr_Occurred(); i++) {
        cols[i] = take_index(args[2 + i], names[i], (long)m);
    }
    double resolution = PyErr_Occurred() ? 0.0 : PyFloat_AsDouble(args[9]);
    double velocity_noise = PyErr_Occurred() ? 0.0 : PyFloat_AsDouble(args[10]);
    if (PyErr_Occurred()) {
        release(a, 7);
        return NULL;
    }
    if (n < 1 || a[4].view.shape[0] != n || a[3].view.shape[0] != n * 12 + 2) {
        release(a, 7);
        PyErr_SetString(PyExc_ValueError, "imu_out needs buf's rows and z n * 12 + 2 draws");
        return NULL;
    }
    for (Py_ssize_t i = 0; i < n; i++) {
        for (int c = 0; c < 12; c++) {
            AT2(a[4], i, c) = (AT2(a[0], i, imu + c) + AT1(a[1], c)) + AT1(a[3], i * 12 + c) * AT1(a[2], c);
        }
    }
    for (int s = 0; s < 2; s++) {
        double q = AT2(a[0], n - 1, cols[s]), dq = AT2(a[0], n - 1, cols[2 + s]);
        /* round half to even (the default rounding mode), as Python's round(), whose integer result
         * has no sign of zero: + 0.0 turns nearbyint's -0.0 into 0.0 */
        AT1(a[5], s) = isfinite(q) ? (nearbyint(q / resolution) + 0.0) * resolution : q;
        double e = 0.0 + velocity_noise * AT1(a[3], n * 12 + s); /* Generator.normal(0.0, velocity_noise) */
        AT1(a[6], s) = dq + e;
    }
    release(a, 7);
    Py_RETURN_NONE;
}

/* ------------------------------------------------------------------ environment */

/* observation(imu, hip_angle, hip_velocity, emg, vibration, context_index, low, high, out)
 *
 * The (30,) float32 observation: the mean of the imu (n, 12) samples, hip angles and velocities (2,)
 * each, emg (8,), vibration (2,), and four context slots, zero but slot context_index (0-3) set to 1
 * when context_index >= 0. A non-finite value becomes 0; every value is then clipped to [low, high]
 * (30,) and rounded to float32. The reference is HipExoEnv._observation in envs/hip_exo.py. */
static PyObject *observation(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (check_nargs(nargs, 9, "observation") != 0) {
        return NULL;
    }
    long context = PyLong_AsLong(args[5]);
    if (context == -1 && PyErr_Occurred()) {
        return NULL;
    }
    if (context > 3) {
        PyErr_Format(PyExc_ValueError, "context_index must be -1 (none) or 0 to 3; got %ld", context);
        return NULL;
    }
    Arr a[8];
    memset(a, 0, sizeof a);
    const Py_ssize_t s_n12[2] = {-1, 12}, s_2[1] = {2}, s_8[1] = {8}, s_30[1] = {30};
    if (take(args[0], &a[0], 2, s_n12, 0, "imu") || take(args[1], &a[1], 1, s_2, 0, "hip_angle")
        || take(args[2], &a[2], 1, s_2, 0, "hip_velocity") || take(args[3], &a[3], 1, s_8, 0, "emg")
        || take(args[4], &a[4], 1, s_2, 0, "vibration") || take(args[6], &a[5], 1, s_30, 0, "low")
        || take(args[7], &a[6], 1, s_30, 0, "high") || take_format(args[8], &a[7], 1, s_30, 1, "out", "f")) {
        release(a, 8);
        return NULL;
    }
    Py_ssize_t n = a[0].view.shape[0];
    if (n < 1) {
        release(a, 8);
        PyErr_SetString(PyExc_ValueError, "imu must have at least one row");
        return NULL;
    }
    double obs[30];
    for (int c = 0; c < 12; c++) {
        double sum = AT2(a[0], 0, c);
        for (Py_ssize_t i = 1; i < n; i++) {
            sum += AT2(a[0], i, c);
        }
        obs[c] = sum / (double)n;
    }
    for (int i = 0; i < 2; i++) {
        obs[12 + i] = AT1(a[1], i);
        obs[14 + i] = AT1(a[2], i);
        obs[24 + i] = AT1(a[4], i);
    }
    for (int i = 0; i < 8; i++) {
        obs[16 + i] = AT1(a[3], i);
    }
    for (int i = 0; i < 4; i++) {
        obs[26 + i] = i == context ? 1.0 : 0.0;
    }
    for (int i = 0; i < 30; i++) {
        double x = isfinite(obs[i]) ? obs[i] : 0.0;
        double lo = AT1(a[5], i), hi = AT1(a[6], i);
        if (x < lo) { /* np.maximum(x, low) then np.minimum(x, high) */
            x = lo;
        }
        if (x > hi) {
            x = hi;
        }
        *(float *)(PTR(a[7]) + i * S(a[7], 0)) = (float)x;
    }
    release(a, 8);
    Py_RETURN_NONE;
}

/* ------------------------------------------------------------------ motor memory */

/* The memory's two arrays and one leg's indices, checked: base (modes, 2, 3, bins) and expected
 * (modes, 2, bins), float64; mode in [0, modes), bin in [0, bins). */
static int memory_arrays(PyObject *base, PyObject *expected, Arr *a, int base_writable, int expected_writable) {
    const Py_ssize_t s_base[4] = {-1, 2, 3, -1}, s_expected[3] = {-1, 2, -1};
    if ((base != NULL && take(base, &a[0], 4, s_base, base_writable, "base"))
        || take(expected, &a[1], 3, s_expected, expected_writable, "expected")) {
        return -1;
    }
    if (base != NULL && (a[0].view.shape[0] != a[1].view.shape[0] || a[0].view.shape[3] != a[1].view.shape[2])) {
        PyErr_SetString(PyExc_ValueError, "base (modes, 2, 3, bins) and expected (modes, 2, bins) disagree");
        return -1;
    }
    return 0;
}

static int memory_index(PyObject *const *args, const Arr *expected, long *mode, long *bin) {
    for (int side = 0; side < 2; side++) {
        mode[side] = PyLong_AsLong(args[side]);
        bin[side] = PyLong_AsLong(args[2 + side]);
        if ((mode[side] == -1 || bin[side] == -1) && PyErr_Occurred()) {
            return -1;
        }
        if (mode[side] < 0 || mode[side] >= expected->view.shape[0] || bin[side] < 0
            || bin[side] >= expected->view.shape[2]) {
            PyErr_Format(PyExc_IndexError, "gait mode %ld or phase bin %ld out of range", mode[side], bin[side]);
            return -1;
        }
    }
    return 0;
}

#define AT4(a, i, j, k, l) \
    (*(double *)(PTR(a) + (i) * S(a, 0) + (j) * S(a, 1) + (k) * S(a, 2) + (l) * S(a, 3)))

/* memory_feedforward(base, expected, mode_left, mode_right, bin_left, bin_right) -> [[hip, knee, ankle], ...]
 *
 * MotorMemory.feedforward: per leg, base[mode, side, :, bin] (Nm) with expected[mode, side, bin]
 * subtracted from the hip's. */
static PyObject *memory_feedforward(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (check_nargs(nargs, 6, "memory_feedforward") != 0) {
        return NULL;
    }
    Arr a[2];
    memset(a, 0, sizeof a);
    long mode[2], bin[2];
    if (memory_arrays(args[0], args[1], a, 0, 0) || memory_index(args + 2, &a[1], mode, bin)) {
        release(a, 2);
        return NULL;
    }
    double q[2][3];
    for (int side = 0; side < 2; side++) {
        for (int j = 0; j < 3; j++) {
            q[side][j] = AT4(a[0], mode[side], side, j, bin[side]);
        }
        q[side][0] = q[side][0] - AT3(a[1], mode[side], side, bin[side]);
    }
    release(a, 2);
    return Py_BuildValue("[[ddd][ddd]]", q[0][0], q[0][1], q[0][2], q[1][0], q[1][1], q[1][2]);
}

/* memory_adapt(expected, mode_left, mode_right, bin_left, bin_right, gain, exo_left, exo_right) -> None
 *
 * MotorMemory.adapt: per leg in order, felt = expected[mode, side, bin] moves to
 * felt + gain * (exo - felt), exo (Nm) the leg's mean assistance. */
static PyObject *memory_adapt(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (check_nargs(nargs, 8, "memory_adapt") != 0) {
        return NULL;
    }
    double gain = PyFloat_AsDouble(args[5]), exo[2];
    exo[0] = PyFloat_AsDouble(args[6]);
    exo[1] = PyFloat_AsDouble(args[7]);
    if (PyErr_Occurred()) {
        return NULL;
    }
    Arr a[2];
    memset(a, 0, sizeof a);
    long mode[2], bin[2];
    if (memory_arrays(NULL, args[0], a, 0, 1) || memory_index(args + 1, &a[1], mode, bin)) {
        release(a, 2);
        return NULL;
    }
    for (int side = 0; side < 2; side++) {
        double felt = AT3(a[1], mode[side], side, bin[side]);
        AT3(a[1], mode[side], side, bin[side]) = felt + gain * (exo[side] - felt);
    }
    release(a, 2);
    Py_RETURN_NONE;
}

/* ------------------------------------------------------------------ trunk balance, every physics step */

/* The stance hips' trunk balance runs inside MuJoCo's physics step: ExoSimulator installs
 * trunk_balance as MuJoCo's mjcb_control callback, which mj_step calls before it computes the
 * actuator forces. The callback knows a simulator's MjData by its address, from a registry that
 * balance_register fills; for any other MjData (another model stepped in the same process) it does
 * nothing. Per registered MjData it writes the two hip feedforward motors' controls
 *
 *     torque = kp (pitch_ref - pitch) + kv (rate_ref - rate)
 *     ctrl[left] = base_left + share_left * torque,  ctrl[right] = base_right + share_right * torque
 *
 * from the pelvis pitch (rad) and pitch rate (rad/s) of the current physics state, and counts the
 * call in params[8]. params (9,) float64: base_left, base_right (Nm), share_left, share_right,
 * pitch_ref (rad), rate_ref (rad/s), kp (Nm/rad), kv (Nm s/rad), calls. The reference is
 * TrunkBalance.reference_step in trunk_balance.py. MuJoCo's headers are not needed: the registry holds the
 * addresses of MjData's qpos, qvel and ctrl arrays, and a reference to the MjData object, which keeps
 * them valid until balance_unregister. A mutex guards the registry: mj_step runs without the GIL. */

#include <pthread.h>
#include <stdint.h>
#include <stdlib.h>

typedef struct {
    const void *data;
    PyObject *owner;
    Arr params;
    const double *qpos, *qvel;
    double *ctrl;
    Py_ssize_t nctrl;
    long qpos_pitch, dof_pitch, act_left, act_right;
} Balance;

static Balance *balances = NULL;
static size_t balance_count = 0, balance_capacity = 0;
static pthread_mutex_t balance_lock = PTHREAD_MUTEX_INITIALIZER;

static void trunk_balance(const void *model, void *data) {
    (void)model;
    pthread_mutex_lock(&balance_lock);
    for (size_t i = 0; i < balance_count; i++) {
        Balance *b = &balances[i];
        if (b->data == data) {
            double *p = (double *)PTR(b->params);
            double torque = p[6] * (p[4] - b->qpos[b->qpos_pitch]) + p[7] * (p[5] - b->qvel[b->dof_pitch]);
            b->ctrl[b->act_left] = p[0] + p[2] * torque;
            b->ctrl[b->act_right] = p[1] + p[3] * torque;
            p[8] += 1.0;
            break;
        }
    }
    pthread_mutex_unlock(&balance_lock);
}

/* A contiguous writable-or-not float64 vector's address, with a check of its length. */
static double *vector_address(PyObject *obj, const char *name, long need, int writable) {
    Arr arr;
    memset(&arr, 0, sizeof arr);
    const Py_ssize_t any[1] = {-1};
    if (take(obj, &arr, 1, any, writable, name) != 0) {
        return NULL;
    }
    double *ptr = (double *)PTR(arr);
    int ok = arr.view.strides[0] == (Py_ssize_t)sizeof(double) && arr.view.shape[0] >= need;
    Py_ssize_t len = arr.view.shape[0];
    release(&arr, 1);
    if (!ok) {
        PyErr_Format(PyExc_ValueError, "%s must be a contiguous float64 vector of at least %ld values; got %zd",
                     name, need, len);
        return NULL;
    }
    return ptr;
}

/* balance_register(data, address, qpos, qvel, ctrl, params, qpos_pitch, dof_pitch, act_left, act_right)
 *
 * data the MjData (kept referenced until balance_unregister), address its C address (MjData._address);
 * qpos, qvel, ctrl its arrays; params (9,) float64 as above (kept referenced); the indices of the
 * pelvis pitch in qpos and qvel and of the left and right hip feedforward motors in ctrl. Replaces an
 * earlier registration of the same address. */
static PyObject *balance_unregister_address(const void *address);

static PyObject *balance_register(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (check_nargs(nargs, 10, "balance_register") != 0) {
        return NULL;
    }
    void *address = nonzero_address(args[1], "address must be an MjData's nonzero address");
    if (address == NULL) {
        return NULL;
    }
    long idx[4];
    for (int k = 0; k < 4; k++) {
        idx[k] = PyLong_AsLong(args[6 + k]);
        if (idx[k] == -1 && PyErr_Occurred()) {
            return NULL;
        }
        if (idx[k] < 0) {
            PyErr_Format(PyExc_ValueError, "balance_register: index %d must be >= 0; got %ld", k, idx[k]);
            return NULL;
        }
    }
    const double *qpos = vector_address(args[2], "qpos", idx[0] + 1, 0);
    const double *qvel = qpos == NULL ? NULL : vector_address(args[3], "qvel", idx[1] + 1, 0);
    double *ctrl = qvel == NULL ? NULL : vector_address(args[4], "ctrl", (idx[2] > idx[3] ? idx[2] : idx[3]) + 1, 1);
    if (ctrl == NULL) {
        return NULL;
    }
    Balance b;
    memset(&b, 0, sizeof b);
    const Py_ssize_t s_9[1] = {9};
    if (take(args[5], &b.params, 1, s_9, 1, "params") != 0) {
        return NULL;
    }
    if (b.params.view.strides[0] != (Py_ssize_t)sizeof(double)) {
        release(&b.params, 1);
        PyErr_SetString(PyExc_ValueError, "params must be a contiguous float64 vector of 9 values");
        return NULL;
    }
    PyObject *gone = balance_unregister_address(address);
    if (gone == NULL) {
        release(&b.params, 1);
        return NULL;
    }
    Py_DECREF(gone);
    b.data = address;
    b.owner = args[0];
    b.qpos = qpos;
    b.qvel = qvel;
    b.ctrl = ctrl;
    b.nctrl = PyObject_Length(args[4]);
    if (b.nctrl < 0) {
        release(&b.params, 1);
        return NULL;
    }
    b.qpos_pitch = idx[0];
    b.dof_pitch = idx[1];
    b.act_left = idx[2];
    b.act_right = idx[3];
    pthread_mutex_lock(&balance_lock);
    if (balance_count == balance_capacity) {
        size_t capacity = balance_capacity ? 2 * balance_capacity : 16;
        Balance *grown = realloc(balances, capacity * sizeof(Balance));
        if (grown == NULL) {
            pthread_mutex_unlock(&balance_lock);
            release(&b.params, 1);
            return PyErr_NoMemory();
        }
        balances = grown;
        balance_capacity = capacity;
    }
    Py_INCREF(b.owner);
    balances[balance_count++] = b;
    pthread_mutex_unlock(&balance_lock);
    Py_RETURN_NONE;
}

/* Remove the registration of `address`; returns True if there was one. */
static PyObject *balance_unregister_address(const void *address) {
    Balance gone;
    int found = 0;
    pthread_mutex_lock(&balance_lock);
    for (size_t i = 0; i < balance_count; i++) {
        if (balances[i].data == address) {
            gone = balances[i];
            balances[i] = balances[--balance_count];
            found = 1;
            break;
        }
    }
    pthread_mutex_unlock(&balance_lock);
    if (found) {
        release(&gone.params, 1);
        Py_DECREF(gone.owner);
    }
    return PyBool_FromLong(found);
}

/* balance_unregister(address) -> bool: forget the MjData at `address`. */
static PyObject *balance_unregister(PyObject *self, PyObject *arg) {
    (void)self;
    void *address = PyLong_AsVoidPtr(arg);
    if (address == NULL && PyErr_Occurred()) {
        return NULL;
    }
    return balance_unregister_address(address);
}

/* balance_callback() -> int: the address of trunk_balance, for mujoco.set_mjcb_control via ctypes. */
static PyObject *balance_callback(PyObject *self, PyObject *unused) {
    (void)self;
    (void)unused;
    return PyLong_FromVoidPtr((void *)(uintptr_t)&trunk_balance);
}

/* ------------------------------------------------------------------ the period's physics steps */

/* physics_period(functions, model_address, data_address, sensordata, buf,
 *                base_left, base_right, share_left, share_right, pitch_ref, rate_ref, controls, order) -> calls
 *
 * ExoSimulator._physics_period's loop: buf.shape[0] MuJoCo steps, each followed by the copy of
 * sensordata (nsensordata,) into the next row of buf (rows, nsensordata), float64, contiguous. Calling
 * mj_step through Python costs about 2,400 instructions a call (the bindings' argument checks, GIL
 * release and error trap) and the row copy as many again; here neither is paid, and the GIL is
 * released once for the whole period.
 *
 * functions (3,) ints: the addresses of MuJoCo's mj_step, and of the two functions of MuJoCo 4.0's
 * log API that set and read the calling thread's log handler (_mjPRIVATE_setTlsLogHandler,
 * _mjPRIVATE_getGlobalLogHandler), which the Python bindings use the same way: for the duration of the
 * loop, a MuJoCo error (mju_error: MuJoCo stops the process where no handler catches it) jumps back
 * here and is raised as RuntimeError with MuJoCo's message; warnings go on to the handler that was in
 * place. model_address, data_address: MjModel._address and MjData._address; sensordata: that MjData's
 * sensordata array (kept alive and not resized by MuJoCo while the loop runs).
 *
 * Before the loop it does TrunkBalance.set_period for the MjData's registered balance (balance_register):
 * the six floats go into params[0:6] and the call count params[8] is zeroed; it returns the count after
 * the loop (float), which the caller checks against the number of steps (TrunkBalance.check_calls).
 * It also writes the period's controls: ctrl[order[k]] = controls[k], controls a list of floats and order
 * bytes of actuator indices (ExoSimulator.step's d.ctrl[order] = controls). For an MjData without a
 * registered balance it ignores the six floats and the controls and returns -1.0. */

#include <setjmp.h>

typedef void (*mj_step_fn)(const void *model, void *data);
typedef void (*log_handler_fn)(const void *message);
typedef log_handler_fn (*set_log_handler_fn)(log_handler_fn handler);
typedef log_handler_fn (*get_log_handler_fn)(void);

/* The leading fields of MuJoCo 4.0's mjLogMessage (mjtype.h): the level (3 = mjLOG_ERROR) and the
 * one-line subject. */
typedef struct {
    int level;
    int topic;
    char subject[1024];
} LogHead;

#define LOG_LEVEL_ERROR 3

static _Thread_local jmp_buf *physics_trap = NULL;
static _Thread_local log_handler_fn physics_forward = NULL;
static _Thread_local char physics_error[1024];

static void physics_log(const void *message) {
    const LogHead *head = (const LogHead *)message;
    if (head->level != LOG_LEVEL_ERROR || physics_trap == NULL) {
        if (physics_forward != NULL) {
            physics_forward(message);
        }
        return;
    }
    snprintf(physics_error, sizeof physics_error, "%s", head->subject);
    longjmp(*physics_trap, 1);
}

static PyObject *physics_period(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (check_nargs(nargs, 13, "physics_period") != 0) {
        return NULL;
    }
    if (!PyList_Check(args[11]) || !PyBytes_Check(args[12])
        || PyList_GET_SIZE(args[11]) != PyBytes_GET_SIZE(args[12])) {
        PyErr_SetString(PyExc_TypeError, "physics_period: controls must be a list of floats and order bytes of "
                        "actuator indices, of the same length");
        return NULL;
    }
    Py_ssize_t ncontrols = PyList_GET_SIZE(args[11]);
    const unsigned char *order = (const unsigned char *)PyBytes_AS_STRING(args[12]);
    double controls[256];
    if (ncontrols > 256) {
        PyErr_SetString(PyExc_ValueError, "physics_period: at most 256 controls");
        return NULL;
    }
    double period[6];
    if (as_doubles(PySequence_Fast_ITEMS(args[11]), ncontrols, controls) != 0 || as_doubles(args + 5, 6, period) != 0) {
        return NULL;
    }
    void *fn[3];
    for (int k = 0; k < 3; k++) {
        PyObject *item = PySequence_GetItem(args[0], k);
        if (item == NULL) {
            return NULL;
        }
        fn[k] = nonzero_address(item, "physics_period: a function address is zero");
        Py_DECREF(item);
        if (fn[k] == NULL) {
            return NULL;
        }
    }
    const char *zero = "physics_period: model and data addresses must be nonzero";
    const void *model = nonzero_address(args[1], zero);
    void *data = model == NULL ? NULL : nonzero_address(args[2], zero);
    if (data == NULL) {
        return NULL;
    }
    Arr a[2];
    memset(a, 0, sizeof a);
    const Py_ssize_t any1[1] = {-1}, any2[2] = {-1, -1};
    /* the buffer protocol holds both arrays while the loop runs without the GIL */
    if (take_buffer(args[3], &a[0], 1, any1, 0, "sensordata", "d")
        || take_buffer(args[4], &a[1], 2, any2, 1, "buf", "d")) {
        release(a, 2);
        return NULL;
    }
    Py_ssize_t rows = a[1].view.shape[0], width = a[0].view.shape[0];
    if (a[1].view.shape[1] != width || a[0].view.strides[0] != (Py_ssize_t)sizeof(double)
        || a[1].view.strides[1] != (Py_ssize_t)sizeof(double)) {
        release(a, 2);
        PyErr_Format(PyExc_ValueError, "physics_period: buf must have rows of %zd contiguous values (sensordata's "
                     "length), and sensordata must be contiguous", width);
        return NULL;
    }
    double *params = NULL;
    Py_ssize_t bad_index = -1;
    pthread_mutex_lock(&balance_lock);
    for (size_t i = 0; i < balance_count; i++) {
        if (balances[i].data == data) {
            params = (double *)PTR(balances[i].params);
            memcpy(params, period, sizeof period);
            params[8] = 0.0;
            for (Py_ssize_t k = 0; k < ncontrols; k++) {
                if (order[k] >= balances[i].nctrl) {
                    bad_index = order[k];
                    break;
                }
                balances[i].ctrl[order[k]] = controls[k];
            }
            break;
        }
    }
    pthread_mutex_unlock(&balance_lock);
    if (bad_index >= 0) {
        release(a, 2);
        PyErr_Format(PyExc_ValueError, "physics_period: actuator index %zd is out of range", bad_index);
        return NULL;
    }
    mj_step_fn step = (mj_step_fn)(uintptr_t)fn[0];
    set_log_handler_fn set_handler = (set_log_handler_fn)(uintptr_t)fn[1];
    get_log_handler_fn global_handler = (get_log_handler_fn)(uintptr_t)fn[2];
    const char *sensors = PTR(a[0]);
    char *out = PTR(a[1]);
    Py_ssize_t row_stride = a[1].view.strides[0];
    size_t row_bytes = (size_t)width * sizeof(double);
    volatile int failed = 0;
    jmp_buf trap;
    Py_BEGIN_ALLOW_THREADS
    log_handler_fn previous = set_handler(physics_log);
    physics_forward = previous != NULL ? previous : global_handler();
    physics_trap = &trap;
    if (setjmp(trap) == 0) {
        for (Py_ssize_t i = 0; i < rows; i++) {
            step(model, data);
            memcpy(out + i * row_stride, sensors, row_bytes);
        }
    } else {
        failed = 1;
    }
    physics_trap = NULL;
    set_handler(previous);
    Py_END_ALLOW_THREADS
    release(a, 2);
    if (failed) {
        PyErr_Format(PyExc_RuntimeError, "MuJoCo error in mj_step: %s", physics_error);
        return NULL;
    }
    double calls = -1.0;
    if (params != NULL) {
        pthread_mutex_lock(&balance_lock);
        calls = params[8];
        pthread_mutex_unlock(&balance_lock);
    }
    return PyFloat_FromDouble(calls);
}

/* _error_callback(mju_error_address) -> int: the address of an mjcb_control callback that calls MuJoCo's
 * mju_error with the message "an error raised by a test callback", for tests/test_kernels.py to check
 * that physics_period raises MuJoCo's errors instead of letting MuJoCo end the process. Tests only. */
typedef void (*mju_error_fn)(const char *format, ...);
static mju_error_fn test_mju_error = NULL;

static void test_error_callback(const void *model, void *data) {
    (void)model;
    (void)data;
    if (test_mju_error != NULL) {
        test_mju_error("%s", "an error raised by a test callback");
    }
}

static PyObject *error_callback(PyObject *self, PyObject *arg) {
    (void)self;
    void *address = nonzero_address(arg, "_error_callback: mju_error's address must be nonzero");
    if (address == NULL) {
        return NULL;
    }
    test_mju_error = (mju_error_fn)(uintptr_t)address;
    return PyLong_FromVoidPtr((void *)(uintptr_t)&test_error_callback);
}

/* ------------------------------------------------------------------ module */


/* ------------------------------------------------------------------ contacts (with MuJoCo's headers) */

/* Where the build found MuJoCo's C headers (setup.py: the mujoco-core package of the build environment),
 * two scans of the contacts of an MjData that read its structs directly; kernels.py uses them only where
 * the MuJoCo library loaded at run time has the headers' version (MUJOCO_HEADER_VERSION, mj_version()),
 * since the structs' layout changes between versions. */

#ifdef OLIVE_BENCH_MUJOCO_HEADERS
#include <mujoco/mujoco.h>

typedef void (*contact_force_fn)(const mjModel *m, const mjData *d, int id, mjtNum result[6]);

/* The per-geom codes of a bytes object (one byte a geom), with its length. */
static int geom_codes(PyObject *obj, const unsigned char **codes, Py_ssize_t *count, const char *name) {
    if (!PyBytes_Check(obj)) {
        PyErr_Format(PyExc_TypeError, "%s must be bytes (one code per geom)", name);
        return -1;
    }
    *codes = (const unsigned char *)PyBytes_AS_STRING(obj);
    *count = PyBytes_GET_SIZE(obj);
    return 0;
}

/* The code of geom g (0 for a geom id outside the codes, such as a flex's -1). */
static int code_of(const unsigned char *codes, Py_ssize_t count, int g) {
    return g >= 0 && g < count ? codes[g] : 0;
}

/* foot_loads(contact_force_address, model_address, data_address, foot_side) -> ((load_l, load_r), (z_l, z_r))
 *
 * FootLoads.loads_and_heights' loop: for each contact in order whose first geom, else second geom, is a
 * foot geom (foot_side[g]: 1 left, 2 right, 0 neither), mj_contactForce's normal force fn (N) is added
 * to that foot's load and fn * the contact's height (m) to its moment; a foot's height is its moment
 * over its load, NaN without load. */
static PyObject *foot_loads(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (check_nargs(nargs, 4, "foot_loads") != 0) {
        return NULL;
    }
    const char *zero = "foot_loads: the function, model and data addresses must be nonzero";
    void *force_address = nonzero_address(args[0], zero);
    const mjModel *m = force_address == NULL ? NULL : (const mjModel *)nonzero_address(args[1], zero);
    const mjData *d = m == NULL ? NULL : (const mjData *)nonzero_address(args[2], zero);
    if (d == NULL) {
        return NULL;
    }
    const unsigned char *side_of;
    Py_ssize_t ngeom;
    if (geom_codes(args[3], &side_of, &ngeom, "foot_side") != 0) {
        return NULL;
    }
    contact_force_fn contact_force = (contact_force_fn)(uintptr_t)force_address;
    double load[2] = {0.0, 0.0}, moment[2] = {0.0, 0.0};
    mjtNum f[6];
    for (int i = 0; i < d->ncon; i++) {
        const mjContact *c = &d->contact[i];
        int side = code_of(side_of, ngeom, c->geom[0]);
        if (side == 0) {
            side = code_of(side_of, ngeom, c->geom[1]);
        }
        if (side == 1 || side == 2) {
            contact_force(m, d, i, f);
            double fn = f[0];
            load[side - 1] += fn;
            moment[side - 1] += fn * c->pos[2];
        }
    }
    return Py_BuildValue("((dd)(dd))", load[0], load[1], load[0] > 0.0 ? moment[0] / load[0] : NAN,
                         load[1] > 0.0 ? moment[1] / load[1] : NAN);
}

/* any_contact(data_address, geoms) -> bool: whether any contact of the MjData touches a geom g with
 * geoms[g] != 0 (ExoSimulator._body_touches_ground's loop). */
static PyObject *any_contact(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (check_nargs(nargs, 2, "any_contact") != 0) {
        return NULL;
    }
    const mjData *d = (const mjData *)nonzero_address(args[0], "any_contact: the data address must be nonzero");
    if (d == NULL) {
        return NULL;
    }
    const unsigned char *marked;
    Py_ssize_t ngeom;
    if (geom_codes(args[1], &marked, &ngeom, "geoms") != 0) {
        return NULL;
    }
    for (int i = 0; i < d->ncon; i++) {
        if (code_of(marked, ngeom, d->contact[i].geom[0]) || code_of(marked, ngeom, d->contact[i].geom[1])) {
            Py_RETURN_TRUE;
        }
    }
    Py_RETURN_FALSE;
}
#endif

static PyMethodDef methods[] = {
    {"effort", (PyCFunction)(void (*)(void))effort, METH_FASTCALL, "EffortModel.step's arithmetic."},
    {"emg_excitation", (PyCFunction)(void (*)(void))emg_excitation, METH_FASTCALL,
     "EmgSynthesizer.excitation's arithmetic."},
    {"emg_step", (PyCFunction)(void (*)(void))emg_step, METH_FASTCALL, "EmgSynthesizer.step's arithmetic."},
    {"vibration", (PyCFunction)(void (*)(void))vibration, METH_FASTCALL, "DeviceSensors.vibration's arithmetic."},
    {"imu_statistics", (PyCFunction)(void (*)(void))imu_statistics, METH_FASTCALL,
     "The reward's IMU statistics: mean forward acceleration and accelerometer-magnitude variance."},
    {"period_summary", (PyCFunction)(void (*)(void))period_summary, METH_FASTCALL,
     "The period's torques, means, guide power and CoM derivatives."},
    {"device_samples", (PyCFunction)(void (*)(void))device_samples, METH_FASTCALL,
     "DeviceSensors.read's arithmetic."},
    {"observation", (PyCFunction)(void (*)(void))observation, METH_FASTCALL,
     "HipExoEnv._observation's arithmetic."},
    {"memory_feedforward", (PyCFunction)(void (*)(void))memory_feedforward, METH_FASTCALL,
     "MotorMemory.feedforward's lookup."},
    {"memory_adapt", (PyCFunction)(void (*)(void))memory_adapt, METH_FASTCALL, "MotorMemory.adapt's update."},
    {"balance_register", (PyCFunction)(void (*)(void))balance_register, METH_FASTCALL,
     "Register an MjData whose hips the trunk balance callback drives."},
    {"balance_unregister", balance_unregister, METH_O, "Forget a registered MjData (by address)."},
    {"balance_callback", balance_callback, METH_NOARGS, "The trunk balance callback's address."},
    {"physics_period", (PyCFunction)(void (*)(void))physics_period, METH_FASTCALL,
     "The period's MuJoCo steps, each followed by the copy of its sensor data."},
    {"_error_callback", error_callback, METH_O, "A control callback that raises a MuJoCo error (tests only)."},
#ifdef OLIVE_BENCH_MUJOCO_HEADERS
    {"foot_loads", (PyCFunction)(void (*)(void))foot_loads, METH_FASTCALL,
     "FootLoads.loads_and_heights' contact loop (needs the headers' MuJoCo version at run time)."},
    {"any_contact", (PyCFunction)(void (*)(void))any_contact, METH_FASTCALL,
     "Whether any contact touches one of the marked geoms (needs the headers' MuJoCo version at run time)."},
#endif
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_kernels",
    "Compiled per-control-period kernels; each mirrors a NumPy reference (see the C source).", -1, methods,
    NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__kernels(void) {
    PyObject *m = PyModule_Create(&module);
#ifdef OLIVE_BENCH_NUMPY_HEADERS
    /* NumPy's C API, for take_format's fast path; where it cannot be imported, the buffer protocol serves */
    if (m != NULL) {
        numpy_api = _import_array() == 0;
        if (!numpy_api) {
            PyErr_Clear();
        }
    }
    if (m != NULL && PyModule_AddIntConstant(m, "NUMPY_FAST_PATH", numpy_api) != 0) {
        Py_DECREF(m);
        return NULL;
    }
#endif
#ifdef OLIVE_BENCH_MUJOCO_HEADERS
    if (m != NULL && PyModule_AddIntConstant(m, "MUJOCO_HEADER_VERSION", mjVERSION_HEADER) != 0) {
        Py_DECREF(m);
        return NULL;
    }
#endif
    return m;
}
