/* A minimal FMI 2.0 co-simulation importer in plain C, for tests/test_body_fmu_c_host.py.
 *
 * Why it exists: the body FMU must run in a host that is not Python (no interpreter in the process
 * before the FMU is loaded). This host knows nothing of Python; it dlopen()s the FMU's binary, looks
 * up the fmi2 functions and drives one instance from a plan file written by the test:
 *
 *   fmi2_cs_host BINARY.so GUID RESOURCE_URI PLAN INPUTS.bin OUTPUTS.bin [--logging-on] [--second-thread]
 *                [--no-dlclose]
 *
 * PLAN is text, one directive a line:
 *   real VR VALUE            fmi2SetReal before initialisation (VALUE as printed by repr())
 *   inputs N VR...           the Real inputs set before each step, values from INPUTS.bin
 *   reals N VR...            the Real variables read after each step
 *   booleans N VR...         the Boolean variables read after each step
 *   steps N H                initialise, then N doSteps of H seconds from t = 0 (t_k = k H), terminate
 * INPUTS.bin holds N rows of the inputs (double); OUTPUTS.bin receives one row per step: the reals,
 * then the booleans as 0.0/1.0 (double).
 *
 * --logging-on: fmi2Instantiate(loggingOn = fmi2True); by default logging is off, as in most importers.
 * --second-thread: after the session on the main thread, the same plan again in a new instance on a
 *   new thread (OUTPUTS.bin.2): a second instantiation in one process, entered from another thread.
 * --no-dlclose: exit with the FMU's binary still loaded, as many hosts do.
 *
 * Every message of the FMU's logger goes to stdout as "LOG <status> <category> [<instance>]: <message>",
 * so the test can check what a failing FMU said. When fmi2Instantiate returns NULL the host, like some
 * real importers, still calls fmi2SetupExperiment and fmi2FreeInstance with the NULL instance: they
 * must refuse it, not crash. Exit codes: 0 all steps done; 2 usage or plan error; 3 the binary could
 * not be loaded; 4 fmi2Instantiate returned NULL; 5 an fmi2 call failed.
 */
#define _POSIX_C_SOURCE 200809L
#include <dlfcn.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#define MAXV 256

static const char *status_name(fmi2Status s)
{
    static const char *names[] = {"OK", "Warning", "Discard", "Error", "Fatal", "Pending"};
    return (s >= 0 && s <= fmi2Pending) ? names[s] : "?";
}

/* The FMU's logger: FMI 2.0 makes the message a printf format */
static void fmu_logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                       fmi2String category, fmi2String message, ...)
{
    (void)env;
    va_list ap;
    va_start(ap, message);
    flockfile(stdout);
    printf("LOG %s %s [%s]: ", status_name(status), category ? category : "", instance ? instance : "");
    vprintf(message ? message : "", ap);
    printf("\n");
    fflush(stdout);
    funlockfile(stdout);
    va_end(ap);
}

static struct {
    fmi2InstantiateTYPE *instantiate;
    fmi2FreeInstanceTYPE *free_instance;
    fmi2SetupExperimentTYPE *setup;
    fmi2EnterInitializationModeTYPE *enter;
    fmi2ExitInitializationModeTYPE *exit_init;
    fmi2SetRealTYPE *set_real;
    fmi2GetRealTYPE *get_real;
    fmi2GetBooleanTYPE *get_boolean;
    fmi2DoStepTYPE *do_step;
    fmi2TerminateTYPE *terminate;
    fmi2GetVersionTYPE *get_version;
} fmi;

struct session {
    const char *guid, *resources, *plan, *inputs;
    fmi2Boolean logging_on;
    char outputs[4096];
    int rc;
};

static void *sym(void *lib, const char *name)
{
    void *f = dlsym(lib, name);
    if (!f) {
        fprintf(stderr, "host: %s missing in the FMU binary: %s\n", name, dlerror());
        exit(3);
    }
    return f;
}

static int read_vrs(FILE *plan, size_t *n, fmi2ValueReference *vr)
{
    if (fscanf(plan, "%zu", n) != 1 || *n > MAXV) return 0;
    for (size_t i = 0; i < *n; i++)
        if (fscanf(plan, "%u", &vr[i]) != 1) return 0;
    return 1;
}

#define CHECK(call)                                                                \
    do {                                                                           \
        fmi2Status st_ = (call);                                                   \
        if (st_ > fmi2Warning) {                                                   \
            fprintf(stderr, "host: %s returned %s\n", #call, status_name(st_));    \
            rc = 5;                                                                \
            goto done;                                                             \
        }                                                                          \
    } while (0)

/* One instance from instantiation to fmi2FreeInstance, driven by the plan; the exit code in s->rc */
static void *run_session(void *arg)
{
    struct session *s = arg;
    FILE *plan = fopen(s->plan, "r");
    if (!plan) {
        fprintf(stderr, "host: cannot open the plan %s\n", s->plan);
        s->rc = 2;
        return NULL;
    }
    fmi2CallbackFunctions cb = {fmu_logger, calloc, free, NULL, NULL};
    fmi2Component c = fmi.instantiate("body", fmi2CoSimulation, s->guid, s->resources, &cb, fmi2False,
                                      s->logging_on);
    if (!c) {
        printf("INSTANTIATE NULL\n");
        /* what a careless importer does next: both must be refused without a crash */
        fmi2Status st = fmi.setup(NULL, fmi2False, 0.0, 0.0, fmi2False, 0.0);
        fmi.free_instance(NULL);
        printf("NULL-CALLS %s\n", status_name(st));
        fflush(stdout);
        fclose(plan);
        s->rc = 4;
        return NULL;
    }
    printf("INSTANTIATE OK\n");
    fflush(stdout);

    int rc = 0;
    size_t n_in = 0, n_re = 0, n_bo = 0;
    fmi2ValueReference vr_in[MAXV], vr_re[MAXV], vr_bo[MAXV];
    fmi2Real in[MAXV], out[2 * MAXV];
    fmi2Boolean bo[MAXV];
    FILE *fin = NULL, *fout = NULL;
    char word[32];
    while (fscanf(plan, "%31s", word) == 1) {
        if (strcmp(word, "real") == 0) {
            fmi2ValueReference vr;
            double v;
            if (fscanf(plan, "%u %lf", &vr, &v) != 2) goto plan_error;
            CHECK(fmi.set_real(c, &vr, 1, &v));
        } else if (strcmp(word, "inputs") == 0) {
            if (!read_vrs(plan, &n_in, vr_in)) goto plan_error;
        } else if (strcmp(word, "reals") == 0) {
            if (!read_vrs(plan, &n_re, vr_re)) goto plan_error;
        } else if (strcmp(word, "booleans") == 0) {
            if (!read_vrs(plan, &n_bo, vr_bo)) goto plan_error;
        } else if (strcmp(word, "steps") == 0) {
            long n;
            double h;
            if (fscanf(plan, "%ld %lf", &n, &h) != 2) goto plan_error;
            CHECK(fmi.setup(c, fmi2False, 0.0, 0.0, fmi2True, n * h));
            CHECK(fmi.enter(c));
            CHECK(fmi.exit_init(c));
            fin = fopen(s->inputs, "rb");
            fout = fopen(s->outputs, "wb");
            if (!fin || !fout) {
                fprintf(stderr, "host: cannot open %s or %s\n", s->inputs, s->outputs);
                rc = 2;
                goto done;
            }
            for (long k = 0; k < n; k++) {
                if (n_in) {
                    if (fread(in, sizeof(double), n_in, fin) != n_in) {
                        fprintf(stderr, "host: %s has fewer than %ld rows\n", s->inputs, n);
                        rc = 2;
                        goto done;
                    }
                    CHECK(fmi.set_real(c, vr_in, n_in, in));
                }
                CHECK(fmi.do_step(c, k * h, h, fmi2True)); /* time is integer steps times h */
                CHECK(fmi.get_real(c, vr_re, n_re, out));
                CHECK(fmi.get_boolean(c, vr_bo, n_bo, bo));
                for (size_t j = 0; j < n_bo; j++) out[n_re + j] = bo[j] ? 1.0 : 0.0;
                fwrite(out, sizeof(double), n_re + n_bo, fout);
            }
            CHECK(fmi.terminate(c));
            printf("STEPS %ld\n", n);
        } else {
            fprintf(stderr, "host: unknown plan directive %s\n", word);
            rc = 2;
            goto done;
        }
    }
    goto done;
plan_error:
    fprintf(stderr, "host: malformed plan line after '%s' in %s\n", word, s->plan);
    rc = 2;
done:
    if (fin) fclose(fin);
    if (fout) fclose(fout);
    fclose(plan);
    fmi.free_instance(c);
    printf("FREED\n");
    fflush(stdout);
    s->rc = rc;
    return NULL;
}

int main(int argc, char **argv)
{
    int second_thread = 0, keep_loaded = 0;
    fmi2Boolean logging_on = fmi2False;
    for (int i = 7; i < argc; i++) {
        if (strcmp(argv[i], "--logging-on") == 0) logging_on = fmi2True;
        else if (strcmp(argv[i], "--second-thread") == 0) second_thread = 1;
        else if (strcmp(argv[i], "--no-dlclose") == 0) keep_loaded = 1;
        else argc = 0; /* unknown option: usage */
    }
    if (argc < 7) {
        fprintf(stderr, "usage: %s BINARY.so GUID RESOURCE_URI PLAN INPUTS.bin OUTPUTS.bin [--logging-on] "
                "[--second-thread] [--no-dlclose]\n", argv[0]);
        return 2;
    }
    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "host: dlopen(%s) failed: %s\n", argv[1], dlerror());
        return 3;
    }
    fmi.instantiate = (fmi2InstantiateTYPE *)sym(lib, "fmi2Instantiate");
    fmi.free_instance = (fmi2FreeInstanceTYPE *)sym(lib, "fmi2FreeInstance");
    fmi.setup = (fmi2SetupExperimentTYPE *)sym(lib, "fmi2SetupExperiment");
    fmi.enter = (fmi2EnterInitializationModeTYPE *)sym(lib, "fmi2EnterInitializationMode");
    fmi.exit_init = (fmi2ExitInitializationModeTYPE *)sym(lib, "fmi2ExitInitializationMode");
    fmi.set_real = (fmi2SetRealTYPE *)sym(lib, "fmi2SetReal");
    fmi.get_real = (fmi2GetRealTYPE *)sym(lib, "fmi2GetReal");
    fmi.get_boolean = (fmi2GetBooleanTYPE *)sym(lib, "fmi2GetBoolean");
    fmi.do_step = (fmi2DoStepTYPE *)sym(lib, "fmi2DoStep");
    fmi.terminate = (fmi2TerminateTYPE *)sym(lib, "fmi2Terminate");
    fmi.get_version = (fmi2GetVersionTYPE *)sym(lib, "fmi2GetVersion");
    printf("VERSION %s\n", fmi.get_version());

    struct session s = {argv[2], argv[3], argv[4], argv[5], logging_on, "", 0};
    snprintf(s.outputs, sizeof s.outputs, "%s", argv[6]);
    run_session(&s);
    int rc = s.rc;
    if (rc == 0 && second_thread) {
        struct session t = s;
        snprintf(t.outputs, sizeof t.outputs, "%s.2", argv[6]);
        pthread_t th;
        if (pthread_create(&th, NULL, run_session, &t) != 0 || pthread_join(th, NULL) != 0) {
            fprintf(stderr, "host: cannot run the second session's thread\n");
            return 2;
        }
        printf("SECOND-THREAD rc=%d\n", t.rc);
        rc = t.rc;
    }
    if (!keep_loaded) {
        dlclose(lib); /* where an FMU's library destructors run: do it, so that a crash there shows */
        printf("UNLOADED\n");
    }
    fflush(stdout);
    return rc;
}
