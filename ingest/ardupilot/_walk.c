/* The record chain of an undamaged DataFlash log, walked record by record (the fast path of
 * ingest.ardupilot.scan; see ingest/ardupilot/walk.py, which calls it and checks it).
 *
 * The NumPy scanner finds every candidate header of the file and links them chunk by chunk,
 * so that damage anywhere is found and skipped (~0.5 s for a 144 MB log). In a log without
 * damage each record's successor is simply at offset + length[type]; this walk follows that
 * chain and gives up (status > 0) at the first thing that is not a complete record of a known
 * type: the NumPy scanner then does the whole file, with its warnings. So this code never
 * decides anything about damage, it only proves there is none.
 *
 *   count(buf, start, lens, lead, counts, tmin, tmax) -> (status, end)
 *       pass 1: records per type (counts, int64[256], added to), min/max of the leading time
 *       field per type (tmin/tmax, int64[256]; lead[t] 1: TimeUS uint64, 2: TimeMS uint32
 *       x 1000) and the offset just past the last record.
 *   fill(buf, start, lens, slot, cursor, out) -> status
 *       pass 2: the offset of each record whose type has slot[t] >= 0, written at
 *       out[cursor[slot[t]]++] (cursor: int64, one per kept type, set by the caller to each
 *       type's first index in out; out: int64, its size bounds every write).
 *
 *   find(buf, lo, hi, third, out) -> n
 *       the offsets p in [lo, hi) where the bytes A3 95 third start (third < 0: any third byte,
 *       which must still lie in buf), in order: n in all, the first len(out) of them written to
 *       out (int64; the caller asks again with room for n when n is larger).
 *
 * Every read is bounds-checked against the buffer and every write against out; the GIL is
 * released while walking (arguments of the wrong size raise ValueError). Status: 0 complete,
 * 1 not a record header at `end`, 2 a record runs past the end of the file (truncated), 3 a
 * record shorter than its leading time field, 4 more records of a kept type than out has room
 * for (the file changed between the passes).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <stdint.h>
#include <string.h>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#define HEAD1 0xA3
#define HEAD2 0x95

/* one step: the record at pos; returns its length (> 0), or 0 with *status set */
static inline Py_ssize_t record_at(const uint8_t *b, Py_ssize_t n, Py_ssize_t pos,
                                   const int64_t *lens, int *status) {
    if (pos + 3 > n || b[pos] != HEAD1 || b[pos + 1] != HEAD2) {
        *status = 1;
        return 0;
    }
    int64_t len = lens[b[pos + 2]];
    if (len < 3) {
        *status = 1;
        return 0;
    }
    if (len > n - pos) {
        *status = 2;
        return 0;
    }
    return (Py_ssize_t)len;
}

static void release(Py_buffer *v, int n) {
    for (int i = 0; i < n; i++)
        PyBuffer_Release(&v[i]);
}

static int sized(Py_buffer *v, Py_ssize_t bytes, const char *what) {
    if (v->len != bytes) {
        PyErr_Format(PyExc_ValueError, "%s: %zd bytes, expected %zd", what, v->len, bytes);
        return 0;
    }
    return 1;
}

/* what one pass does at each record: pass 1 counts (counts != NULL), pass 2 fills */
typedef struct {
    const int8_t *lead;
    int64_t *counts, *tmin, *tmax;                /* pass 1 */
    const int64_t *slot;                          /* pass 2 */
    int64_t *cursor, *out;
    Py_ssize_t n_cursor, n_out;
} Visit;

/* one pass over the records from *pos; returns the status, *pos where it stopped */
static int walk(const uint8_t *b, Py_ssize_t n, Py_ssize_t *at, const int64_t *L, Visit *v) {
    int status = 0;
    Py_ssize_t pos = *at;
    while (pos < n) {
        Py_ssize_t len = record_at(b, n, pos, L, &status);
        if (!len)
            break;
        uint8_t t = b[pos + 2];
        if (v->counts) {
            v->counts[t] += 1;
            int8_t kind = v->lead[t];
            if (kind) {
                int64_t val;
                if (kind == 1 && len >= 11) {
                    uint64_t u;
                    memcpy(&u, b + pos + 3, 8); /* little-endian hosts (checked by the caller) */
                    val = (int64_t)u;
                } else if (kind == 2 && len >= 7) {
                    uint32_t u;
                    memcpy(&u, b + pos + 3, 4);
                    val = (int64_t)u * 1000;
                } else {
                    status = 3; /* a leading time field longer than its record: NumPy's case */
                    break;
                }
                if (val < v->tmin[t])
                    v->tmin[t] = val;
                if (val > v->tmax[t])
                    v->tmax[t] = val;
            }
        } else {
            int64_t s = v->slot[t];
            if (s >= 0) {
                if (s >= v->n_cursor || v->cursor[s] < 0 || v->cursor[s] >= v->n_out) {
                    status = 4;
                    break;
                }
                v->out[v->cursor[s]++] = (int64_t)pos;
            }
        }
        pos += len;
    }
    *at = pos;
    return status;
}

static PyObject *walk_count(PyObject *self, PyObject *args) {
    Py_buffer v[6]; /* buf, lens, lead, counts, tmin, tmax */
    Py_ssize_t start;
    (void)self;
    if (!PyArg_ParseTuple(args, "y*ny*y*w*w*w*", &v[0], &start, &v[1], &v[2], &v[3], &v[4],
                          &v[5]))
        return NULL;
    PyObject *res = NULL;
    if (sized(&v[1], 257 * 8, "lens") && sized(&v[2], 256, "lead") &&
        sized(&v[3], 256 * 8, "counts") && sized(&v[4], 256 * 8, "tmin") &&
        sized(&v[5], 256 * 8, "tmax")) {
        Visit visit = {v[2].buf, v[3].buf, v[4].buf, v[5].buf, NULL, NULL, NULL, 0, 0};
        Py_ssize_t pos = start < 0 ? v[0].len : start;
        int status;
        Py_BEGIN_ALLOW_THREADS
        status = walk(v[0].buf, v[0].len, &pos, v[1].buf, &visit);
        Py_END_ALLOW_THREADS
        res = Py_BuildValue("in", status, pos);
    }
    release(v, 6);
    return res;
}

static PyObject *walk_fill(PyObject *self, PyObject *args) {
    Py_buffer v[5]; /* buf, lens, slot, cursor, out */
    Py_ssize_t start;
    (void)self;
    if (!PyArg_ParseTuple(args, "y*ny*y*w*w*", &v[0], &start, &v[1], &v[2], &v[3], &v[4]))
        return NULL;
    PyObject *res = NULL;
    if (sized(&v[1], 257 * 8, "lens") && sized(&v[2], 256 * 8, "slot")) {
        Visit visit = {NULL, NULL, NULL, NULL, v[2].buf, v[3].buf, v[4].buf, v[3].len / 8,
                       v[4].len / 8};
        Py_ssize_t pos = start < 0 ? v[0].len : start;
        int status;
        Py_BEGIN_ALLOW_THREADS
        status = walk(v[0].buf, v[0].len, &pos, v[1].buf, &visit);
        Py_END_ALLOW_THREADS
        res = PyLong_FromLong(status);
    }
    release(v, 5);
    return res;
}

/* the positions in [lo, end) of A3 95 third (third < 0: any), end <= n - 2; returns how many,
 * the first cap of them written to out */
static Py_ssize_t find_headers(const uint8_t *b, Py_ssize_t lo, Py_ssize_t end, int third,
                               int64_t *out, Py_ssize_t cap) {
    Py_ssize_t found = 0, p = lo;
#if defined(__SSE2__)
    /* 16 positions at a time: the three bytes compared at p, p + 1, p + 2 (p + 18 <= n) */
    const __m128i h1 = _mm_set1_epi8((char)HEAD1), h2 = _mm_set1_epi8((char)HEAD2);
    const __m128i h3 = _mm_set1_epi8((char)(third < 0 ? 0 : third));
    for (; p + 16 <= end; p += 16) {
        __m128i m = _mm_and_si128(
            _mm_cmpeq_epi8(_mm_loadu_si128((const __m128i *)(b + p)), h1),
            _mm_cmpeq_epi8(_mm_loadu_si128((const __m128i *)(b + p + 1)), h2));
        if (third >= 0)
            m = _mm_and_si128(m,
                              _mm_cmpeq_epi8(_mm_loadu_si128((const __m128i *)(b + p + 2)), h3));
        unsigned bits = (unsigned)_mm_movemask_epi8(m);
        while (bits) {
            int i = __builtin_ctz(bits);
            if (found < cap)
                out[found] = (int64_t)(p + i);
            found++;
            bits &= bits - 1;
        }
    }
#endif
    for (; p < end; p++) {
        if (b[p] == HEAD1 && b[p + 1] == HEAD2 && (third < 0 || b[p + 2] == third)) {
            if (found < cap)
                out[found] = (int64_t)p;
            found++;
        }
    }
    return found;
}

static PyObject *walk_find(PyObject *self, PyObject *args) {
    Py_buffer v[2]; /* buf, out */
    Py_ssize_t lo, hi;
    int third;
    (void)self;
    if (!PyArg_ParseTuple(args, "y*nniw*", &v[0], &lo, &hi, &third, &v[1]))
        return NULL;
    PyObject *res = NULL;
    if (third > 255) {
        PyErr_SetString(PyExc_ValueError, "third: a byte (0-255) or negative for any");
    } else {
        Py_ssize_t n = v[0].len, end = hi < n - 2 ? hi : n - 2, found = 0;
        if (lo < 0)
            lo = 0;
        if (end > lo) {
            Py_BEGIN_ALLOW_THREADS
            found = find_headers(v[0].buf, lo, end, third, v[1].buf, v[1].len / 8);
            Py_END_ALLOW_THREADS
        }
        res = PyLong_FromSsize_t(found);
    }
    release(v, 2);
    return res;
}

static PyMethodDef methods[] = {
    {"count", walk_count, METH_VARARGS, "pass 1 of the record walk (see the module source)"},
    {"fill", walk_fill, METH_VARARGS, "pass 2 of the record walk (see the module source)"},
    {"find", walk_find, METH_VARARGS, "offsets of record headers (see the module source)"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_walk", "The record walk of an undamaged DataFlash log.", -1, methods,
    NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__walk(void) { return PyModule_Create(&module); }
