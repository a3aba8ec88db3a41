/* The mission script language (docs/language.md): a
 * compiler to register-VM code and its interpreter, embeddable in a process.
 *
 * No global state: every function takes the VM it works on, and several VMs
 * may live in one process. Errors are return codes; the text of the last error
 * (every compile error, one per line, or a runtime error with its call stack)
 * is auv_vm_error(). Nothing here ever exits the process.
 *
 * Limits: every call from the host into the VM runs under an instruction
 * budget (counted on backward jumps and calls), a call-depth limit and a
 * memory cap; exceeding one is a runtime error and the VM stays usable.
 */
#ifndef AUV_SCRIPT_H
#define AUV_SCRIPT_H

#include <stddef.h>
#include <stdint.h>
#include <stdbool.h>

#ifdef __cplusplus
extern "C" {
#endif

typedef struct auv_vm auv_vm;

/* Result codes. */
enum {
    AUV_OK = 0,
    AUV_ERR_COMPILE = 1, /* the source has errors: auv_vm_error() lists all of them */
    AUV_ERR_RUNTIME = 2, /* a runtime error (budget, stack, memory included) */
    AUV_ERR_NOTFOUND = 3, /* no such function, method, type or member */
    AUV_ERR_ARGS = 4,     /* bad arguments from the host (wrong type, arity) */
    AUV_ERR_IO = 5,       /* a file could not be read */
};

typedef enum {
    AUV_NULL = 0,
    AUV_REAL,
    AUV_VECTOR,
    AUV_STRING,
    AUV_LIST,
    AUV_OBJECT, /* instance of a script class or behavior */
    AUV_NATIVE, /* instance of a type registered by the host */
} auv_type;

/* A value. Vectors are held inline (x in u.n, then y, z): they never allocate.
 * Strings, lists and objects point into the VM's heap; a value held by the
 * host across calls must be kept alive with auv_vm_hold(). */
typedef struct auv_value {
    uint32_t type;
    uint32_t aux;
    union {
        double n;
        void *o;
    } u;
    double y, z;
} auv_value;

static inline auv_value auv_null(void) { auv_value v = {AUV_NULL, 0, {0}, 0, 0}; return v; }
static inline auv_value auv_real(double n) { auv_value v = {AUV_REAL, 0, {0}, 0, 0}; v.u.n = n; return v; }
static inline auv_value auv_vector(double x, double y, double z)
{
    auv_value v = {AUV_VECTOR, 0, {0}, y, z};
    v.u.n = x;
    return v;
}

typedef void (*auv_print_fn)(void *ud, const char *text, size_t len);

typedef struct auv_vm_options {
    uint64_t budget;      /* budget of each host call (0: the default, AUV_DEFAULT_BUDGET) */
    size_t memory_limit;  /* bytes the script may hold (0: the default, AUV_DEFAULT_MEMORY) */
    int max_depth;        /* call depth (0: the default, AUV_DEFAULT_DEPTH) */
    auv_print_fn print;   /* where print() writes (NULL: stdout) */
    void *print_ud;
} auv_vm_options;

#define AUV_DEFAULT_BUDGET 500000000ull
#define AUV_DEFAULT_MEMORY (256u * 1024u * 1024u)
#define AUV_DEFAULT_DEPTH 1000

auv_vm *auv_vm_new(const auv_vm_options *opt);
void auv_vm_free(auv_vm *vm);
/* Changes the limits for later calls (0 keeps the current one). */
void auv_vm_set_limits(auv_vm *vm, uint64_t budget, size_t memory_limit, int max_depth);
/* Text of the last error (empty when none). */
const char *auv_vm_error(const auv_vm *vm);

/* Compiles a script and runs its global initializers. Several files may be
 * loaded into one VM; later ones see the earlier ones' declarations. Natives
 * must be registered before the scripts that call them are loaded. */
int auv_vm_load_file(auv_vm *vm, const char *path);
int auv_vm_load_string(auv_vm *vm, const char *name, const char *source);

/* Writes a listing of the VM code of everything loaded so far. */
void auv_vm_disassemble(auv_vm *vm, void (*out)(void *ud, const char *line), void *ud);

/* Calls a top-level function by name and arity. result may be NULL. */
int auv_vm_call(auv_vm *vm, const char *function, int argc, const auv_value *argv, auv_value *result);
bool auv_vm_has_function(auv_vm *vm, const char *function, int argc);
/* Calls a method of an object (script or native) by name and arity. */
int auv_vm_call_method(auv_vm *vm, auv_value object, const char *method, int argc, const auv_value *argv,
                       auv_value *result);
bool auv_vm_has_method(auv_vm *vm, auv_value object, const char *method, int argc);
/* Creates an instance of a script class or behavior through its constructor. */
int auv_vm_new_object(auv_vm *vm, const char *type, int argc, const auv_value *argv, auv_value *out);
/* Name of the type of a value ("real", "vector", "Waypoint", ...). */
const char *auv_vm_type_name(auv_vm *vm, auv_value v);

/* Members of script objects (and the members of native types). */
int auv_vm_get_member(auv_vm *vm, auv_value object, const char *member, auv_value *out);
int auv_vm_set_member(auv_vm *vm, auv_value object, const char *member, auv_value value);
/* Globals by name. */
int auv_vm_get_global(auv_vm *vm, const char *name, auv_value *out);
int auv_vm_set_global(auv_vm *vm, const char *name, auv_value value);

/* A global the scripts can read but not assign (PI, E are predefined). */
int auv_vm_define_constant(auv_vm *vm, const char *name, auv_value value);

/* Configurations (docs/language.md, "Configuration files"): every key becomes a
 * global named "section.key", in definition order; `include` reads files
 * relative to the including one. Compile and evaluation errors are all
 * reported in the FILE:LINE:COL: error: form. */
int auv_vm_load_config(auv_vm *vm, const char *path, const char *text);
/* One override "section.key=expr", evaluated after the file (may use its values). */
int auv_vm_config_override(auv_vm *vm, const char *text);
/* The globals, in definition order: name, value and where it was (last) defined. */
int auv_vm_global_count(const auv_vm *vm);
const char *auv_vm_global_name(const auv_vm *vm, int i);
auv_value auv_vm_global_value(const auv_vm *vm, int i);
const char *auv_vm_global_file(const auv_vm *vm, int i);
int auv_vm_global_line(const auv_vm *vm, int i);
bool auv_vm_global_is_constant(const auv_vm *vm, int i);

/* Handles keep a heap value alive (a GC root) until released. */
typedef struct auv_handle auv_handle;
auv_handle *auv_vm_hold(auv_vm *vm, auv_value v);
auv_value auv_handle_value(const auv_handle *h);
void auv_vm_release(auv_vm *vm, auv_handle *h);

/* Strings and lists made by the host. The result is only safe until the next
 * allocation unless stored in the VM or held. */
int auv_vm_string(auv_vm *vm, const char *text, size_t len, auv_value *out);
const char *auv_value_string(auv_value v, size_t *len); /* NULL unless a string */
int auv_vm_list(auv_vm *vm, auv_value *out);
int auv_vm_list_add(auv_vm *vm, auv_value list, auv_value item);
size_t auv_list_size(auv_value list);
auv_value auv_list_get(auv_value list, size_t i);
/* The string form of a value (docs/language.md, "Values and types"), like snprintf. Objects with a
 * toString() are printed through it. */
int auv_vm_format(auv_vm *vm, auv_value v, char *buf, size_t len);
/* Shortest text that reads back to the same double ("30", "0.1", "1e+21"). */
int auv_format_real(double n, char *buf, size_t len);

/* Natives. A native returns AUV_OK with *ret set (it starts as null), or
 * reports an error with auv_vm_raise() and returns what that returns. self
 * is the receiver for methods, NULL for functions. */
typedef int (*auv_native_fn)(auv_vm *vm, void *ud, auv_value *self, int argc, const auv_value *argv,
                             auv_value *ret);
int auv_vm_raise(auv_vm *vm, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
/* arity -1 takes any number of arguments. Registering again replaces. */
int auv_vm_register_function(auv_vm *vm, const char *name, int arity, auv_native_fn fn, void *ud);

/* Native types: instances carry size bytes of host data, finalize is called
 * when the GC frees one (may be NULL). Members have a getter (and a setter, or
 * NULL for read-only). */
typedef struct auv_native_type auv_native_type;
typedef int (*auv_getter_fn)(auv_vm *vm, void *data, auv_value *out);
typedef int (*auv_setter_fn)(auv_vm *vm, void *data, auv_value value);
auv_native_type *auv_vm_register_type(auv_vm *vm, const char *name, size_t size, void (*finalize)(void *data));
int auv_type_member(auv_native_type *t, const char *name, auv_getter_fn get, auv_setter_fn set);
int auv_type_method(auv_native_type *t, const char *name, int arity, auv_native_fn fn, void *ud);
/* A new instance: *data points to its zeroed host data. */
int auv_vm_new_native(auv_vm *vm, auv_native_type *t, auv_value *out, void **data);
/* The same for an instance whose host data will own `held` bytes more (a camera
 * frame, say): they count in the heap's size, so the collector runs as often as
 * that memory needs and the memory cap holds it too. */
int auv_vm_new_native_holding(auv_vm *vm, auv_native_type *t, size_t held, auv_value *out, void **data);
/* The host data of a native value of type t, or NULL. */
void *auv_native_data(auv_value v, const auv_native_type *t);

/* Statistics of the heap, for tests and tools. */
size_t auv_vm_memory(const auv_vm *vm);
void auv_vm_gc(auv_vm *vm);

#ifdef __cplusplus
}
#endif
#endif
