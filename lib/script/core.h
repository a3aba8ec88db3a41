/* Internals shared by the stages of the script engine: values and heap
 * objects, compiled functions and classes, the VM state. Not a public header. */
#ifndef AUV_SCRIPT_CORE_H
#define AUV_SCRIPT_CORE_H

#include "script/script.h"
#include "script/opcodes.h"

#include <stdarg.h>
#include <stdio.h>
#include <string.h>

typedef auv_value Value;

typedef enum { OBJ_STRING, OBJ_LIST, OBJ_INSTANCE, OBJ_NATIVE } ObjKind;

typedef struct Obj {
    struct Obj *next;
    uint8_t kind;
    uint8_t marked;
    uint32_t size; /* bytes accounted for this object (its own block) */
} Obj;

typedef struct {
    Obj h;
    uint32_t len;
    uint32_t hash;
    char chars[];
} ObjString;

typedef struct {
    Obj h;
    uint32_t count, cap;
    Value *items;
} ObjList;

struct Class;
typedef struct {
    Obj h;
    struct Class *cls;
    Value fields[];
} ObjInstance;

typedef struct {
    Obj h;
    auv_native_type *type;
    void *data; /* points just after the header, aligned */
} ObjNative;

#define IS(v, t) ((v).type == (t))
#define AS_STR(v) ((ObjString *)(v).u.o)
#define AS_LIST(v) ((ObjList *)(v).u.o)
#define AS_INST(v) ((ObjInstance *)(v).u.o)
#define AS_NATIVE(v) ((ObjNative *)(v).u.o)
#define IS_HEAP(v) ((v).type >= AUV_STRING)

static inline Value val_obj(uint32_t type, void *o)
{
    Value v = {type, 0, {0}, 0, 0};
    v.u.o = o;
    return v;
}

/* A compiled function or method. Owned by the VM (not collected). */
typedef struct Cache {
    int sym;      /* member or method name */
    int nargs;    /* for method calls */
    int builtin;  /* method id on built-in types (BM_*), or a vector component 0-2 for members, or -1 */
    const void *cls; /* last receiver class or native type */
    void *target;    /* its method (Function or NativeMethod) */
    int slot;        /* its member slot */
} Cache;

typedef struct Function {
    char *name; /* "fib", "Waypoint.onThink" */
    int index;  /* in vm->fns */
    const char *file;
    int line;
    int arity;
    int nregs;   /* registers the frame uses */
    int nlocals; /* registers 1+arity .. nlocals-1 are locals set to null at entry */
    struct Class *cls; /* the class of a method, NULL for a function */
    bool is_ctor;
    uint32_t *code;
    int *lines; /* line of each code word */
    int ncode;
    Value *consts;
    int nconsts;
    Cache *caches;
    int ncaches;
} Function;

typedef struct Method {
    int sym;
    int arity;
    Function *fn;
} Method;

typedef struct Class {
    char *name;
    int sym;
    bool is_behavior;
    int nfields;
    int *field_syms;
    Value *field_defaults; /* what a new instance starts with; lists made by the constructor */
    bool *field_is_list;
    Method *methods;
    int nmethods;
    Function *init;       /* implicit constructor when members need code, or NULL */
    const char *file;
    int line;
} Class;

typedef struct NativeFn {
    char *name;
    int sym;
    int arity;
    auv_native_fn fn;
    void *ud;
    bool pure; /* allowed in a configuration */
} NativeFn;

typedef struct NativeMember {
    int sym;
    auv_getter_fn get;
    auv_setter_fn set;
} NativeMember;

typedef struct NativeMethod {
    int sym;
    int arity;
    auv_native_fn fn;
    void *ud;
} NativeMethod;

struct auv_native_type {
    auv_vm *vm;
    char *name;
    size_t size;
    void (*finalize)(void *);
    NativeMember *members;
    int nmembers;
    NativeMethod *methods;
    int nmethods;
};

struct auv_handle {
    struct auv_handle *prev, *next;
    Value v;
};

typedef struct Frame {
    Function *fn;
    const uint32_t *ip;
    Value *base;
} Frame;

/* A table from names to small integers, used for symbols. */
typedef struct SymTab {
    char **names;
    uint32_t *hashes;
    int count, cap;
    int *slots; /* open addressing, -1 empty */
    int nslots;
} SymTab;

typedef struct Global {
    int sym;
    Value v;
    const char *file;
    int line;
    bool is_const;
} Global;

struct auv_vm {
    auv_vm_options opt;
    SymTab syms;
    Global *globals;
    int nglobals, capglobals;
    Function **fns;
    int nfns, capfns;
    Class **classes;
    int nclasses, capclasses;
    NativeFn *natives;
    int nnatives, capnatives;
    auv_native_type **types;
    int ntypes, captypes;
    char **files; /* names of loaded files, kept for diagnostics */
    int nfiles;

    Value *stack;
    Value *stack_end;
    Frame *frames;
    int nframes;
    int max_frames;
    int host_depth; /* nested entries from natives back into the VM */

    Obj *objects;
    size_t bytes;      /* held by heap objects */
    size_t next_gc;
    size_t limit;
    auv_handle *handles;
    Value *temp_roots[16];
    int ntemp;
    Obj **gray;
    int ngray, capgray;
    bool gc_off;

    uint64_t budget;
    int64_t budget_left;

    char *err;
    size_t errlen, errcap;
    char *listing; /* scratch for disassembly */
};

/* Built-in method ids on vectors, lists and strings. */
enum {
    BM_NONE = -1,
    BM_ABS,
    BM_NORM,
    BM_DOT,
    BM_CROSS,
    BM_SIZE,
    BM_ADD,
    BM_REMOVE,
    BM_LENGTH,
    BM_SUBSTR,
};
int scr_builtin_method_id(const char *name);

/* symbols (value.c) */
int scr_sym_intern(SymTab *t, const char *name, size_t len);
int scr_sym_find(const SymTab *t, const char *name, size_t len);
void scr_sym_free(SymTab *t);
uint32_t scr_hash_bytes(const char *s, size_t n);

/* heap (gc.c) */
void *scr_vm_alloc_obj(auv_vm *vm, ObjKind kind, size_t size);
/* The same, counting `held` more bytes (host memory the object owns) in the heap's
 * size: toward the collector's next run and the memory cap. */
void *scr_vm_alloc_obj_holding(auv_vm *vm, ObjKind kind, size_t size, size_t held);
ObjString *scr_vm_new_string(auv_vm *vm, const char *s, size_t len);
ObjList *scr_vm_new_list(auv_vm *vm, uint32_t cap);
bool scr_vm_list_push(auv_vm *vm, ObjList *l, Value v);
ObjInstance *scr_vm_new_instance(auv_vm *vm, Class *c);
void scr_vm_collect(auv_vm *vm);
void scr_vm_free_objects(auv_vm *vm);
bool scr_vm_reserve(auv_vm *vm, size_t more); /* accounts memory outside objects (list storage) */
void scr_vm_unreserve(auv_vm *vm, size_t less);
static inline void vm_push_root(auv_vm *vm, Value *v) { vm->temp_roots[vm->ntemp++] = v; }
static inline void vm_pop_root(auv_vm *vm) { vm->ntemp--; }

/* values (value.c) */
bool scr_val_equal(Value a, Value b);
static inline bool val_truthy(Value v)
{
    return !(v.type == AUV_NULL || (v.type == AUV_REAL && v.u.n == 0));
}
const char *scr_val_type_name(Value v);
/* A growing text buffer. */
typedef struct Buf {
    char *p;
    size_t len, cap;
    bool oom;
} Buf;
void scr_buf_add(Buf *b, const char *s, size_t n);
void scr_buf_addc(Buf *b, char c);
void scr_buf_printf(Buf *b, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
void scr_buf_free(Buf *b);
int scr_fmt_real(double n, char *buf); /* buf >= 32 bytes */
/* The string form; calls toString() of objects (may raise). quoted: the
 * language's own syntax (strings in quotes), for configurations. */
int scr_val_to_buf(auv_vm *vm, Value v, Buf *b, bool quoted, int depth);

/* errors (vm.c) */
void scr_vm_error_reset(auv_vm *vm);
void scr_vm_error_add(auv_vm *vm, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
int scr_vm_runtime_error(auv_vm *vm, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
int scr_vm_vruntime_error(auv_vm *vm, const char *fmt, va_list ap);

/* interpreter (vm.c) */
int scr_vm_call_function(auv_vm *vm, Function *fn, Value self, int argc, const Value *argv, Value *result);
int scr_vm_invoke(auv_vm *vm, Value self, int sym, int argc, const Value *argv, Value *result, bool *found);
Method *scr_class_find_method(const Class *c, int sym, int arity);
bool scr_class_has_method_named(const Class *c, int sym);
int scr_class_find_field(const Class *c, int sym);
Class *scr_vm_find_class(auv_vm *vm, int sym);
int scr_vm_find_global(auv_vm *vm, int sym);
int scr_vm_add_global(auv_vm *vm, int sym, const char *file, int line);
int scr_vm_find_native(auv_vm *vm, int sym, int arity);
int scr_vm_new_object_value(auv_vm *vm, Class *c, Function *ctor, int argc, const Value *argv, Value *out);
Function *scr_vm_find_function(auv_vm *vm, int sym, int arity);
int scr_vm_add_function(auv_vm *vm, Function *fn);
void scr_function_free(Function *fn);
void scr_class_free(Class *c);
bool scr_vm_enter_host(auv_vm *vm); /* start of a call from the host: resets the budget */
void scr_vm_leave_host(auv_vm *vm);

/* Work proportional to data (copying a long string, shifting a list) counts
 * against the budget too, one unit per 2 bytes, so that no loop within the
 * budget can run for minutes. Returns an error code when it runs out. */
int scr_vm_charge(auv_vm *vm, size_t bytes);

/* built-ins (builtins.c) */
void scr_builtins_register(auv_vm *vm);
int scr_builtin_call_method(auv_vm *vm, int id, Value *self, int argc, const Value *argv, Value *ret);

/* compiler (compiler.c) */
int scr_compile_source(auv_vm *vm, const char *file, const char *src, Function **load_fn);
/* One configuration key's value, in its section (N_SECTION), as a function to run. */
struct Node;
struct Diags;
struct Arena;
int scr_compile_config_expr(auv_vm *vm, const char *file, const struct Node *section, struct Node *expr, struct Diags *diags,
                        struct Arena *arena, Function **out);

/* disassembler (debug.c) */
void scr_disassemble_function(const Function *fn, const auv_vm *vm, Buf *out);

#endif
