/* pythonfmu_shim: the binary of a pythonfmu FMU that also runs in a host that is not Python.
 *
 * Why: pythonfmu's prebuilt export library (shipped in the FMU as binaries/linux64/libpythonfmu-export.so)
 * has undefined Py* symbols and no libpython dependency, so a C host cannot even load it; and when
 * libpython is preloaded, pythonfmu initialises Python on a worker thread of its own and enters the
 * interpreter from the host's thread with PyGILState_Ensure/Release, which creates and destroys a thread
 * state around every call. pybind11 (Exudyn) caches the thread state it saw when its module was first
 * imported; after that state is destroyed, Exudyn's next gil_scoped_acquire takes a freed state:
 * "Fatal Python error: take_gil: PyMUTEX_LOCK(gil->mutex) failed" or a segfault (docs/body.md).
 *
 * What this library does, once per process, at the first fmi2Instantiate:
 *   1. If a Python is already initialised in the process (fmpy, libcosimpy: a Python host), it uses it:
 *      nothing is loaded, nothing is configured, results are those of pythonfmu alone.
 *   2. Otherwise it chooses an interpreter: $<ENV_VAR> (SHIM_ENV_VAR, e.g. QUADRUPED_BODY_PYTHON: the path
 *      of a python executable, a venv's bin/python included), else the one recorded at build time in
 *      resources/python_interpreter.txt. It asks that interpreter where its shared libpython is
 *      (sysconfig), dlopen()s it with RTLD_GLOBAL (so pythonfmu's undefined symbols resolve to it), checks
 *      that it is the same version as the interpreter, and initialises it *on the calling thread* with
 *      sys.executable = the interpreter (so a venv's site-packages are found exactly as when that python
 *      runs), without touching the host's signal handlers, locale or stdio; then it releases the GIL
 *      (PyEval_SaveThread) and keeps that main thread state for the life of the process.
 *   3. It loads pythonfmu's export library from its own folder and forwards every fmi2 call to it.
 * Each thread that calls into the FMU gets one thread state that lives as long as the thread ("pinned":
 * one PyGILState_Ensure that is never released), so pythonfmu's per-call Ensure/Release only nests and
 * never destroys a thread state that pybind11 may have cached.
 *
 * Python is never finalised: numpy, numba and Exudyn cannot be initialised twice in one process, and a
 * host may load the FMU again; libpython is opened RTLD_NODELETE for that reason.
 *
 * pythonfmu 0.7 keeps its interpreter state in a global std::shared_ptr that its library destructor
 * resets (finalizePythonInterpreter). The library has GNU-unique symbols, so glibc never unloads it, and
 * at exit() its C++ static destructor runs before that library destructor: the reset then releases the
 * freed control block again (valgrind: "Invalid read of size 4 at finalizePythonInterpreter ... inside a
 * block of size 128 free'd"; depending on the heap, "free(): corrupted unsorted chunks" in a later
 * library's destructor) -- in every host, fmpy included, once an instance was made. The shim calls
 * finalizePythonInterpreter itself from an atexit handler registered after loading the library: handlers
 * run last-in first-out, so that runs while the shared_ptr is alive and leaves it empty, and the two
 * later resets find nothing to release. The same handler runs when a host dlclose()s the shim.
 *
 * Failure (no such interpreter, no shared libpython, another Python version than the one this binary was
 * compiled for, a missing resources folder, an import error in the slave) makes fmi2Instantiate log a
 * message through the host's logger and return NULL; every other fmi2 function given a NULL instance
 * returns fmi2Error (fmi2FreeInstance(NULL) does nothing).
 *
 * Python.h is included only for the types and layouts of PyConfig/PyPreConfig/PyStatus (of the Python
 * version the FMU was built with); every Python function is looked up with dlsym, so the library itself
 * has no undefined Python symbol and loads in any host.
 */
#define _GNU_SOURCE
#include <Python.h>

#include <dlfcn.h>
#include <errno.h>
#include <fcntl.h>
#include <pthread.h>
#include <spawn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include "fmi2Functions.h"

#ifndef SHIM_ENV_VAR
#error "compile with -DSHIM_ENV_VAR=\"NAME\": the environment variable that chooses the Python interpreter"
#endif
#define EXPORT_LIBRARY "libpythonfmu-export.so"
#define RECORDED_INTERPRETER "python_interpreter.txt"
#define MSG_LEN 4096
/* Messages are built with snprintf into fixed buffers: an over-long message is cut, which is what we
 * want; paths cannot exceed PATH_MAX (4096) on Linux. gcc's worst-case estimates would flag every one. */
#pragma GCC diagnostic ignored "-Wformat-truncation"

extern char **environ;

/* ---- the Python functions used here (looked up, never linked) -------------------------------- */
static struct {
    __typeof__(&Py_IsInitialized) IsInitialized;
    __typeof__(&Py_GetVersion) GetVersion;
    __typeof__(&PyGILState_Ensure) GILState_Ensure;
    __typeof__(&PyEval_SaveThread) Eval_SaveThread;
    __typeof__(&PyPreConfig_InitPythonConfig) PreConfig_InitPythonConfig;
    __typeof__(&Py_PreInitialize) PreInitialize;
    __typeof__(&PyConfig_InitPythonConfig) Config_InitPythonConfig;
    __typeof__(&PyConfig_SetBytesString) Config_SetBytesString;
    __typeof__(&PyConfig_Clear) Config_Clear;
    __typeof__(&Py_InitializeFromConfig) InitializeFromConfig;
    __typeof__(&PyStatus_Exception) Status_Exception;
} py;

/* ---- pythonfmu's export library ------------------------------------------------------------------ */
static struct {
    fmi2InstantiateTYPE *Instantiate;
    fmi2FreeInstanceTYPE *FreeInstance;
    fmi2SetDebugLoggingTYPE *SetDebugLogging;
    fmi2SetupExperimentTYPE *SetupExperiment;
    fmi2EnterInitializationModeTYPE *EnterInitializationMode;
    fmi2ExitInitializationModeTYPE *ExitInitializationMode;
    fmi2TerminateTYPE *Terminate;
    fmi2ResetTYPE *Reset;
    fmi2GetRealTYPE *GetReal;
    fmi2GetIntegerTYPE *GetInteger;
    fmi2GetBooleanTYPE *GetBoolean;
    fmi2GetStringTYPE *GetString;
    fmi2SetRealTYPE *SetReal;
    fmi2SetIntegerTYPE *SetInteger;
    fmi2SetBooleanTYPE *SetBoolean;
    fmi2SetStringTYPE *SetString;
    fmi2GetFMUstateTYPE *GetFMUstate;
    fmi2SetFMUstateTYPE *SetFMUstate;
    fmi2FreeFMUstateTYPE *FreeFMUstate;
    fmi2SerializedFMUstateSizeTYPE *SerializedFMUstateSize;
    fmi2SerializeFMUstateTYPE *SerializeFMUstate;
    fmi2DeSerializeFMUstateTYPE *DeSerializeFMUstate;
    fmi2GetDirectionalDerivativeTYPE *GetDirectionalDerivative;
    fmi2SetRealInputDerivativesTYPE *SetRealInputDerivatives;
    fmi2GetRealOutputDerivativesTYPE *GetRealOutputDerivatives;
    fmi2DoStepTYPE *DoStep;
    fmi2CancelStepTYPE *CancelStep;
    fmi2GetStatusTYPE *GetStatus;
    fmi2GetRealStatusTYPE *GetRealStatus;
    fmi2GetIntegerStatusTYPE *GetIntegerStatus;
    fmi2GetBooleanStatusTYPE *GetBooleanStatus;
    fmi2GetStringStatusTYPE *GetStringStatus;
} fwd;

/* 0: not ready (a failure before libpython was loaded can be retried, e.g. after fixing the variable);
 * 1: ready; -1: Python was loaded or initialised and failed: no retry can succeed in this process. */
static int state;
static char permanent_failure[MSG_LEN];
/* which interpreter this process uses, for the messages of later failures */
static char interpreter_used[MSG_LEN];
static pthread_mutex_t setup_lock = PTHREAD_MUTEX_INITIALIZER;
static __thread int thread_pinned;

static void fmu_log(const fmi2CallbackFunctions *f, fmi2String instance, fmi2Status status, const char *fmt, ...)
    __attribute__((format(printf, 4, 5)));

static void fmu_log(const fmi2CallbackFunctions *f, fmi2String instance, fmi2Status status, const char *fmt, ...)
{
    static const char *category[] = {"logAll", "logStatusWarning", "logStatusDiscard", "logStatusError",
                                     "logStatusFatal", "logAll"};
    char msg[MSG_LEN];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    if (f && f->logger) /* the logger takes a printf format: pass the message as an argument */
        f->logger(f->componentEnvironment, instance ? instance : "", status, category[status], "%s", msg);
    else
        fprintf(stderr, "%s: %s\n", instance ? instance : "pythonfmu_shim", msg);
}

/* ---- choosing and asking the interpreter --------------------------------------------------------- */

/* "file:///a%20b/resources/" (or file:/..., file://localhost/..., a plain absolute path, as some hosts
 * pass) -> "/a b/resources"; 0 if it is not a local file */
static int uri_to_path(const char *uri, char *out, size_t n)
{
    if (!uri) return 0;
    if (strncmp(uri, "file://", 7) == 0) {
        uri += 7;
        if (strncmp(uri, "localhost/", 10) == 0) uri += 9;
        else if (uri[0] != '/') return 0; /* another host's file */
    } else if (strncmp(uri, "file:/", 6) == 0) {
        uri += 5;
    } else if (uri[0] != '/') {
        return 0;
    }
    size_t k = 0;
    for (const char *p = uri; *p; p++) {
        if (k + 1 >= n) return 0;
        unsigned hex;
        if (p[0] == '%' && p[1] && p[2] && sscanf(p + 1, "%2x", &hex) == 1) {
            out[k++] = (char)hex;
            p += 2;
        } else {
            out[k++] = *p;
        }
    }
    while (k > 1 && out[k - 1] == '/') k--;
    out[k] = '\0';
    return 1;
}

static int read_first_line(const char *path, char *out, size_t n)
{
    FILE *f = fopen(path, "r");
    if (!f) return 0;
    int ok = fgets(out, (int)n, f) != NULL;
    fclose(f);
    if (ok) out[strcspn(out, "\r\n")] = '\0';
    return ok && out[0];
}

/* What the interpreter says about itself: line 1 its version (x.y.z), then the shared libpythons its
 * sysconfig names that exist. Python 2 compatible, so that a wrong choice gets a clear message. -S: no
 * site import, which does not change these answers and saves most of the start-up. */
static const char QUERY[] =
    "import os, sys, sysconfig\n"
    "v = sysconfig.get_config_var\n"
    "print('%d.%d.%d' % tuple(sys.version_info[:3]))\n"
    "for d in (v('LIBDIR'), os.path.join(v('LIBDIR') or '', v('MULTIARCH') or '')):\n"
    "    for n in (v('INSTSONAME'), v('LDLIBRARY')):\n"
    "        if d and n and '.so' in n and os.path.isfile(os.path.join(d, n)):\n"
    "            print(os.path.join(d, n))\n";

/* runs `exe -S -c QUERY`, its stdout and stderr into out; 1 if it exited with 0 */
static int ask_interpreter(const char *exe, char *out, size_t n, char *err, size_t en)
{
    int fd[2];
    /* close-on-exec: a child another host thread forks meanwhile must not hold the pipe open */
    if (pipe2(fd, O_CLOEXEC) != 0) {
        snprintf(err, en, "pipe: %s", strerror(errno));
        return 0;
    }
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_adddup2(&fa, fd[1], 1); /* dup2 clears close-on-exec on 1 and 2 */
    posix_spawn_file_actions_adddup2(&fa, fd[1], 2);
    char *argv[] = {(char *)exe, "-S", "-c", (char *)QUERY, NULL};
    pid_t pid;
    int rc = posix_spawn(&pid, exe, &fa, NULL, argv, environ);
    posix_spawn_file_actions_destroy(&fa);
    close(fd[1]);
    if (rc != 0) {
        close(fd[0]);
        snprintf(err, en, "cannot run %s: %s", exe, strerror(rc));
        return 0;
    }
    size_t k = 0;
    ssize_t got;
    while ((got = read(fd[0], out + k, n - 1 - k)) > 0 || (got < 0 && errno == EINTR))
        if (got > 0) k += (size_t)got;
    out[k] = '\0';
    close(fd[0]);
    int status = 0;
    pid_t w;
    while ((w = waitpid(pid, &status, 0)) < 0 && errno == EINTR) {}
    /* w < 0 (ECHILD): the host ignores SIGCHLD, so the child was reaped unseen; its answer decides */
    if (w == pid && (!WIFEXITED(status) || WEXITSTATUS(status) != 0)) {
        snprintf(err, en, "%s -S -c <sysconfig query> failed (status %d): %s", exe, status, out);
        return 0;
    }
    return 1;
}

/* ---- loading and starting Python ----------------------------------------------------------------- */

static int bind_python(void *lib)
{
#define BIND(field, name) ((py.field = (__typeof__(py.field))dlsym(lib, name)) != NULL)
    return BIND(IsInitialized, "Py_IsInitialized") && BIND(GetVersion, "Py_GetVersion") &&
           BIND(GILState_Ensure, "PyGILState_Ensure") && BIND(Eval_SaveThread, "PyEval_SaveThread") &&
           BIND(PreConfig_InitPythonConfig, "PyPreConfig_InitPythonConfig") &&
           BIND(PreInitialize, "Py_PreInitialize") && BIND(Config_InitPythonConfig, "PyConfig_InitPythonConfig") &&
           BIND(Config_SetBytesString, "PyConfig_SetBytesString") && BIND(Config_Clear, "PyConfig_Clear") &&
           BIND(InitializeFromConfig, "Py_InitializeFromConfig") && BIND(Status_Exception, "PyStatus_Exception");
#undef BIND
}

/* A thread state for the calling thread that outlives every call (see the head of this file). Ensure
 * leaves the GIL held only if it was not held before; then give it back, keeping the state. */
static void pin_thread(void)
{
    if (thread_pinned) return;
    if (py.GILState_Ensure() == PyGILState_UNLOCKED) py.Eval_SaveThread();
    thread_pinned = 1;
}

/* Python initialised on this thread, as the interpreter `exe` would be, sparing the host's process state */
static int start_python(const char *exe, char *err, size_t en)
{
    PyPreConfig pre;
    py.PreConfig_InitPythonConfig(&pre);
    pre.configure_locale = 0; /* do not setlocale() in the host */
    pre.utf8_mode = 1;        /* what Python does itself under the C locale of a plain host */
    PyStatus st = py.PreInitialize(&pre);
    if (py.Status_Exception(st)) {
        snprintf(err, en, "Py_PreInitialize: %s", st.err_msg ? st.err_msg : "failed");
        return 0;
    }
    PyConfig cfg;
    py.Config_InitPythonConfig(&cfg);
    cfg.install_signal_handlers = 0; /* SIGINT stays the host's */
    cfg.configure_c_stdio = 0;       /* the host's stdio buffering stays */
    cfg.parse_argv = 0;
    /* sys.executable = the interpreter: getpath then finds its prefix, a venv's pyvenv.cfg and
     * site-packages as when it runs itself (PYTHONPATH and PYTHONHOME are honoured the same way) */
    st = py.Config_SetBytesString(&cfg, &cfg.executable, exe);
    if (!py.Status_Exception(st)) st = py.InitializeFromConfig(&cfg);
    py.Config_Clear(&cfg);
    if (py.Status_Exception(st)) {
        snprintf(err, en, "initialising Python from %s: %s%s%s", exe, st.func ? st.func : "",
                 st.func ? ": " : "", st.err_msg ? st.err_msg : "failed");
        return 0;
    }
    py.Eval_SaveThread(); /* release the GIL; the main thread state stays with this thread */
    return 1;
}

/* libpython for `exe`: dlopen()ed globally, same version as the interpreter. 0 and a message if not. */
static void *load_libpython(const char *exe, const char *origin, char *err, size_t en)
{
    char answer[MSG_LEN], why[MSG_LEN];
    if (access(exe, X_OK) != 0) {
        snprintf(err, en, "the Python interpreter %s (%s) is not an executable file: %s. Set %s to the "
                 "python executable of an environment with this FMU's packages", exe, origin, strerror(errno),
                 SHIM_ENV_VAR);
        return NULL;
    }
    if (!ask_interpreter(exe, answer, sizeof answer, why, sizeof why)) {
        snprintf(err, en, "the Python interpreter %s (%s) did not answer: %s", exe, origin, why);
        return NULL;
    }
    char *save = NULL, *version = strtok_r(answer, "\n", &save);
    char want[32];
    snprintf(want, sizeof want, "%d.%d.", PY_MAJOR_VERSION, PY_MINOR_VERSION);
    if (!version || strncmp(version, want, strlen(want)) != 0) {
        snprintf(err, en, "the Python interpreter %s (%s) is Python %s; this FMU's binary embeds Python %d.%d "
                 "(the version it was built with). Set %s to a Python %d.%d", exe, origin, version ? version : "?",
                 PY_MAJOR_VERSION, PY_MINOR_VERSION, SHIM_ENV_VAR, PY_MAJOR_VERSION, PY_MINOR_VERSION);
        return NULL;
    }
    char tried[MSG_LEN] = "";
    for (char *lib = strtok_r(NULL, "\n", &save); lib; lib = strtok_r(NULL, "\n", &save)) {
        /* first privately: a library that is rejected must not stay in the global scope, where it would
         * serve pythonfmu's undefined symbols */
        void *h = dlopen(lib, RTLD_NOW | RTLD_LOCAL);
        if (!h) {
            snprintf(tried + strlen(tried), sizeof tried - strlen(tried), " %s (%s);", lib, dlerror());
            continue;
        }
        __typeof__(&Py_GetVersion) get_version = (__typeof__(get_version))dlsym(h, "Py_GetVersion");
        /* "3.11.7 (main, ...)": the library must be the interpreter's own release, not a namesake */
        const char *lv = get_version ? get_version() : "";
        size_t vl = strlen(version);
        if (strncmp(lv, version, vl) != 0 || (lv[vl] != ' ' && lv[vl] != '\0')) {
            snprintf(tried + strlen(tried), sizeof tried - strlen(tried), " %s (is %.20s);", lib,
                     get_version ? lv : "not a libpython");
            dlclose(h);
            continue;
        }
        /* accepted: into the global scope, for good (head of this file) */
        void *g = dlopen(lib, RTLD_NOW | RTLD_GLOBAL | RTLD_NODELETE | RTLD_NOLOAD);
        dlclose(h);
        if (!g || !bind_python(g)) {
            snprintf(tried + strlen(tried), sizeof tried - strlen(tried), " %s (%s);", lib,
                     g ? "lacks the embedding API" : dlerror());
            continue;
        }
        snprintf(interpreter_used, sizeof interpreter_used, "%s (Python %s, %s; %s)", exe, version, origin, lib);
        return g;
    }
    snprintf(err, en, "the Python interpreter %s (%s, Python %s) has no usable shared libpython:%s (a Python "
             "built without --enable-shared cannot be embedded; pyenv: PYTHON_CONFIGURE_OPTS=--enable-shared)",
             exe, origin, version, tried[0] ? tried : " its sysconfig names none");
    return NULL;
}

static void *export_library;

/* at exit, or when the host unloads the shim: pythonfmu's interpreter state reset while it is alive (head
 * of this file); its PyState only joins a thread that has long ended, as Python was running before it */
static void release_export_library(void)
{
    if (!export_library) return;
    void (*finalize)(void) = (void (*)(void))dlsym(export_library, "finalizePythonInterpreter");
    if (finalize) finalize();
    memset(&fwd, 0, sizeof fwd); /* any later call is refused, not sent to a library being torn down */
    state = 0;
    dlclose(export_library);
    export_library = NULL;
}

static int bind_export_library(char *err, size_t en)
{
    Dl_info self;
    if (!dladdr((void *)&bind_export_library, &self) || !self.dli_fname) {
        snprintf(err, en, "cannot find the FMU binary's own folder (dladdr)");
        return 0;
    }
    char path[MSG_LEN];
    snprintf(path, sizeof path, "%s", self.dli_fname);
    char *slash = strrchr(path, '/');
    snprintf(slash ? slash + 1 : path, sizeof path - (size_t)(slash ? slash + 1 - path : 0), "%s", EXPORT_LIBRARY);
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        snprintf(err, en, "cannot load pythonfmu's export library: %s", dlerror());
        return 0;
    }
    export_library = lib;
    atexit(release_export_library); /* see the head of this file */
#define BIND(field) \
    if (!(fwd.field = (__typeof__(fwd.field))dlsym(lib, "fmi2" #field))) { \
        snprintf(err, en, "%s has no fmi2" #field, path); \
        return 0; \
    }
    BIND(Instantiate) BIND(FreeInstance) BIND(SetDebugLogging) BIND(SetupExperiment) BIND(EnterInitializationMode)
    BIND(ExitInitializationMode) BIND(Terminate) BIND(Reset) BIND(GetReal) BIND(GetInteger) BIND(GetBoolean)
    BIND(GetString) BIND(SetReal) BIND(SetInteger) BIND(SetBoolean) BIND(SetString) BIND(GetFMUstate)
    BIND(SetFMUstate) BIND(FreeFMUstate) BIND(SerializedFMUstateSize) BIND(SerializeFMUstate)
    BIND(DeSerializeFMUstate) BIND(GetDirectionalDerivative) BIND(SetRealInputDerivatives)
    BIND(GetRealOutputDerivatives) BIND(DoStep) BIND(CancelStep) BIND(GetStatus) BIND(GetRealStatus)
    BIND(GetIntegerStatus) BIND(GetBooleanStatus) BIND(GetStringStatus)
#undef BIND
    return 1;
}

/* Python and the export library ready in this process; 0 and a message if not (see `state`). */
static int setup(const char *resources, char *err, size_t en)
{
    if (state == 1) return 1;
    if (state == -1) {
        snprintf(err, en, "%s", permanent_failure);
        return 0;
    }
    /* 1. a Python host: its interpreter, untouched */
    py.IsInitialized = (__typeof__(py.IsInitialized))dlsym(RTLD_DEFAULT, "Py_IsInitialized");
    if (py.IsInitialized && py.IsInitialized()) {
        py.GILState_Ensure = (__typeof__(py.GILState_Ensure))dlsym(RTLD_DEFAULT, "PyGILState_Ensure");
        py.Eval_SaveThread = (__typeof__(py.Eval_SaveThread))dlsym(RTLD_DEFAULT, "PyEval_SaveThread");
        if (!py.GILState_Ensure || !py.Eval_SaveThread) {
            snprintf(err, en, "the process's Python lacks PyGILState_Ensure or PyEval_SaveThread");
            return 0;
        }
        snprintf(interpreter_used, sizeof interpreter_used, "the host process's own Python");
    } else {
        /* 2. our own: the interpreter chosen by the variable, else the one recorded at build time */
        char exe[MSG_LEN], origin[MSG_LEN];
        const char *env = getenv(SHIM_ENV_VAR);
        if (env && env[0]) {
            snprintf(exe, sizeof exe, "%s", env);
            snprintf(origin, sizeof origin, "from %s", SHIM_ENV_VAR);
        } else {
            char record[MSG_LEN];
            snprintf(record, sizeof record, "%s/%s", resources, RECORDED_INTERPRETER);
            if (!read_first_line(record, exe, sizeof exe)) {
                snprintf(err, en, "%s is not set and %s cannot be read: set %s to the python executable of "
                         "an environment with this FMU's packages", SHIM_ENV_VAR, record, SHIM_ENV_VAR);
                return 0;
            }
            snprintf(origin, sizeof origin, "recorded at build time in resources/%s; %s overrides it",
                     RECORDED_INTERPRETER, SHIM_ENV_VAR);
        }
        void *lib = load_libpython(exe, origin, err, en);
        if (!lib) return 0; /* nothing of Python started: a corrected variable can succeed later */
        if (!py.IsInitialized()) {
            if (!start_python(exe, err, en)) {
                state = -1;
                snprintf(permanent_failure, sizeof permanent_failure, "%s", err);
                return 0;
            }
        }
    }
    if (!bind_export_library(err, en)) {
        state = -1;
        snprintf(permanent_failure, sizeof permanent_failure, "%s", err);
        return 0;
    }
    state = 1;
    return 1;
}

/* pythonfmu goes on with a NULL class (and crashes) when slavemodule.txt or the script it names cannot be
 * read: check first */
static int check_resources(const char *resources, char *err, size_t en)
{
    char path[MSG_LEN], module[MSG_LEN];
    struct stat sb;
    if (stat(resources, &sb) != 0 || !S_ISDIR(sb.st_mode)) {
        snprintf(err, en, "the resource location %s is not a folder", resources);
        return 0;
    }
    snprintf(path, sizeof path, "%s/slavemodule.txt", resources);
    if (!read_first_line(path, module, sizeof module)) {
        snprintf(err, en, "%s is missing or empty: not the resources folder of this FMU", path);
        return 0;
    }
    snprintf(path, sizeof path, "%s/%s.py", resources, module);
    if (access(path, R_OK) != 0) {
        snprintf(err, en, "the slave script %s cannot be read: %s", path, strerror(errno));
        return 0;
    }
    return 1;
}

/* ---- the FMI 2.0 functions ------------------------------------------------------------------------ */

FMI2_Export const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

FMI2_Export const char *fmi2GetVersion(void) { return fmi2Version; }

FMI2_Export fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                                          fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                                          fmi2Boolean visible, fmi2Boolean loggingOn)
{
    char resources[MSG_LEN], err[MSG_LEN];
    if (!uri_to_path(fmuResourceLocation, resources, sizeof resources)) {
        fmu_log(functions, instanceName, fmi2Error, "fmi2Instantiate: the resource location %s is not a local "
                "file URI", fmuResourceLocation ? fmuResourceLocation : "(NULL)");
        return NULL;
    }
    if (!check_resources(resources, err, sizeof err)) {
        fmu_log(functions, instanceName, fmi2Error, "fmi2Instantiate: %s", err);
        return NULL;
    }
    pthread_mutex_lock(&setup_lock);
    int ok = setup(resources, err, sizeof err);
    pthread_mutex_unlock(&setup_lock);
    if (!ok) {
        fmu_log(functions, instanceName, state == -1 ? fmi2Fatal : fmi2Error, "fmi2Instantiate: %s", err);
        return NULL;
    }
    pin_thread();
    if (loggingOn) fmu_log(functions, instanceName, fmi2OK, "Python: %s", interpreter_used);
    /* pythonfmu drops every message, its own fatal ones included, while logging is off: instantiate with
     * logging on, so that why it failed (an ImportError, say) reaches the host, then set the host's choice.
     * It strips "file://" and decodes only "%20": give it the very folder checked above. */
    char uri[MSG_LEN + 8];
    snprintf(uri, sizeof uri, "file://%s", resources);
    fmi2Component c = fwd.Instantiate(instanceName, fmuType, fmuGUID, uri, functions, visible, fmi2True);
    if (!c) {
        fmu_log(functions, instanceName, fmi2Error, "fmi2Instantiate failed in Python %s: the environment needs "
                "this FMU's packages (%s chooses the python executable)", interpreter_used, SHIM_ENV_VAR);
        return NULL;
    }
    if (!loggingOn && fwd.SetDebugLogging(c, fmi2False, 0, NULL) > fmi2Warning) {
        fwd.FreeInstance(c);
        fmu_log(functions, instanceName, fmi2Error, "fmi2Instantiate: switching logging off failed");
        return NULL;
    }
    return c;
}

FMI2_Export void fmi2FreeInstance(fmi2Component c)
{
    if (!c || !fwd.FreeInstance) return;
    pin_thread();
    fwd.FreeInstance(c);
}

/* Every other function: refuse a NULL instance (what a failed fmi2Instantiate leaves a careless host with;
 * pythonfmu would dereference it), else pin the calling thread's Python state and forward. */
#define FORWARD(field, params, args)                  \
    FMI2_Export fmi2Status fmi2##field params         \
    {                                                 \
        if (!c || !fwd.field) return fmi2Error;       \
        pin_thread();                                 \
        return fwd.field args;                        \
    }

FORWARD(SetDebugLogging, (fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]), (c, on, n, cat))
FORWARD(SetupExperiment, (fmi2Component c, fmi2Boolean tol_defined, fmi2Real tol, fmi2Real start,
                          fmi2Boolean stop_defined, fmi2Real stop), (c, tol_defined, tol, start, stop_defined, stop))
FORWARD(EnterInitializationMode, (fmi2Component c), (c))
FORWARD(ExitInitializationMode, (fmi2Component c), (c))
FORWARD(Terminate, (fmi2Component c), (c))
FORWARD(Reset, (fmi2Component c), (c))
FORWARD(GetReal, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]), (c, vr, n, v))
FORWARD(GetInteger, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]), (c, vr, n, v))
FORWARD(GetBoolean, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]), (c, vr, n, v))
FORWARD(GetString, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]), (c, vr, n, v))
FORWARD(SetReal, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]), (c, vr, n, v))
FORWARD(SetInteger, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]),
        (c, vr, n, v))
FORWARD(SetBoolean, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]),
        (c, vr, n, v))
FORWARD(SetString, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]),
        (c, vr, n, v))
FORWARD(GetFMUstate, (fmi2Component c, fmi2FMUstate *s), (c, s))
FORWARD(SetFMUstate, (fmi2Component c, fmi2FMUstate s), (c, s))
FORWARD(FreeFMUstate, (fmi2Component c, fmi2FMUstate *s), (c, s))
FORWARD(SerializedFMUstateSize, (fmi2Component c, fmi2FMUstate s, size_t *size), (c, s, size))
FORWARD(SerializeFMUstate, (fmi2Component c, fmi2FMUstate s, fmi2Byte bytes[], size_t size), (c, s, bytes, size))
FORWARD(DeSerializeFMUstate, (fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *s),
        (c, bytes, size, s))
FORWARD(GetDirectionalDerivative, (fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                   const fmi2ValueReference z[], size_t nz, const fmi2Real dv[], fmi2Real dz[]),
        (c, u, nu, z, nz, dv, dz))
FORWARD(SetRealInputDerivatives, (fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                  const fmi2Integer order[], const fmi2Real v[]), (c, vr, n, order, v))
FORWARD(GetRealOutputDerivatives, (fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                   const fmi2Integer order[], fmi2Real v[]), (c, vr, n, order, v))
FORWARD(DoStep, (fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean no_set_prior), (c, t, h, no_set_prior))
FORWARD(CancelStep, (fmi2Component c), (c))
FORWARD(GetStatus, (fmi2Component c, const fmi2StatusKind k, fmi2Status *v), (c, k, v))
FORWARD(GetRealStatus, (fmi2Component c, const fmi2StatusKind k, fmi2Real *v), (c, k, v))
FORWARD(GetIntegerStatus, (fmi2Component c, const fmi2StatusKind k, fmi2Integer *v), (c, k, v))
FORWARD(GetBooleanStatus, (fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v), (c, k, v))
FORWARD(GetStringStatus, (fmi2Component c, const fmi2StatusKind k, fmi2String *v), (c, k, v))
