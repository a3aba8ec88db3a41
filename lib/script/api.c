/* The embedding API (script.h): VMs, loading, calls from the host, natives,
 * handles, and the evaluation of configuration files. */
#include "script/ast.h"
#include "script/core.h"

#include <errno.h>
#include <stdlib.h>

#define STACK_VALUES (128 * 1024)

static void print_stdout(void *ud, const char *text, size_t len)
{
    (void)ud;
    fwrite(text, 1, len, stdout);
}

auv_vm *auv_vm_new(const auv_vm_options *opt)
{
    auv_vm *vm = calloc(1, sizeof *vm);
    if (!vm) return NULL;
    if (opt) vm->opt = *opt;
    if (!vm->opt.print) vm->opt.print = print_stdout;
    vm->budget = vm->opt.budget ? vm->opt.budget : AUV_DEFAULT_BUDGET;
    vm->limit = vm->opt.memory_limit ? vm->opt.memory_limit : AUV_DEFAULT_MEMORY;
    vm->max_frames = vm->opt.max_depth > 0 ? vm->opt.max_depth : AUV_DEFAULT_DEPTH;
    vm->next_gc = 1u << 20;
    vm->stack = calloc(STACK_VALUES, sizeof(Value));
    vm->frames = calloc((size_t)vm->max_frames + 1, sizeof(Frame));
    if (!vm->stack || !vm->frames) {
        auv_vm_free(vm);
        return NULL;
    }
    vm->stack_end = vm->stack + STACK_VALUES;
    scr_builtins_register(vm);
    return vm;
}

void auv_vm_free(auv_vm *vm)
{
    if (!vm) return;
    scr_vm_free_objects(vm);
    for (int i = 0; i < vm->nfns; i++) scr_function_free(vm->fns[i]);
    free(vm->fns);
    for (int i = 0; i < vm->nclasses; i++) scr_class_free(vm->classes[i]);
    free(vm->classes);
    for (int i = 0; i < vm->nnatives; i++) free(vm->natives[i].name);
    free(vm->natives);
    for (int i = 0; i < vm->ntypes; i++) {
        auv_native_type *t = vm->types[i];
        free(t->name);
        free(t->members);
        free(t->methods);
        free(t);
    }
    free(vm->types);
    for (int i = 0; i < vm->nfiles; i++) free(vm->files[i]);
    free(vm->files);
    while (vm->handles) {
        auv_handle *n = vm->handles->next;
        free(vm->handles);
        vm->handles = n;
    }
    free(vm->globals);
    scr_sym_free(&vm->syms);
    free(vm->stack);
    free(vm->frames);
    free(vm->err);
    free(vm->listing);
    free(vm);
}

void auv_vm_set_limits(auv_vm *vm, uint64_t budget, size_t memory_limit, int max_depth)
{
    if (budget) vm->budget = budget;
    if (memory_limit) vm->limit = memory_limit;
    if (max_depth > 0 && vm->nframes == 0) {
        Frame *f = realloc(vm->frames, ((size_t)max_depth + 1) * sizeof *f);
        if (f) {
            vm->frames = f;
            vm->max_frames = max_depth;
        }
    }
}

const char *auv_vm_error(const auv_vm *vm) { return vm->err ? vm->err : ""; }
size_t auv_vm_memory(const auv_vm *vm) { return vm->bytes; }
void auv_vm_gc(auv_vm *vm)
{
    if (vm->nframes == 0) scr_vm_collect(vm);
}

/* File names live as long as the VM: functions and globals point at them. */
static const char *keep_name(auv_vm *vm, const char *name)
{
    for (int i = 0; i < vm->nfiles; i++)
        if (strcmp(vm->files[i], name) == 0) return vm->files[i];
    char **f = realloc(vm->files, ((size_t)vm->nfiles + 1) * sizeof *f);
    if (!f) return "?";
    vm->files = f;
    char *copy = strdup(name);
    if (!copy) return "?";
    vm->files[vm->nfiles++] = copy;
    return copy;
}

static char *read_file(const char *path, size_t *len)
{
    FILE *f = fopen(path, "rb");
    if (!f) return NULL;
    Buf b = {0};
    char chunk[65536];
    size_t n;
    while ((n = fread(chunk, 1, sizeof chunk, f)) > 0) scr_buf_add(&b, chunk, n);
    bool err = ferror(f);
    fclose(f);
    if (err || b.oom) {
        scr_buf_free(&b);
        return NULL;
    }
    if (!b.p) scr_buf_add(&b, "", 0);
    if (memchr(b.p, '\0', b.len)) { /* text only: a NUL would end the source early */
        for (size_t i = 0; i < b.len; i++)
            if (!b.p[i]) b.p[i] = ' ';
    }
    if (len) *len = b.len;
    return b.p;
}

int auv_vm_load_string(auv_vm *vm, const char *name, const char *source)
{
    if (vm->nframes) return AUV_ERR_ARGS;
    scr_vm_error_reset(vm);
    const char *file = keep_name(vm, name);
    Function *load = NULL;
    int rc = scr_compile_source(vm, file, source, &load);
    if (rc != AUV_OK) return rc;
    return scr_vm_call_function(vm, load, auv_null(), 0, NULL, NULL);
}

int auv_vm_load_file(auv_vm *vm, const char *path)
{
    char *src = read_file(path, NULL);
    if (!src) {
        scr_vm_error_reset(vm);
        scr_vm_error_add(vm, "%s: error: cannot read the file: %s\n", path, strerror(errno ? errno : EIO));
        return AUV_ERR_IO;
    }
    int rc = auv_vm_load_string(vm, path, src);
    free(src);
    return rc;
}

void auv_vm_disassemble(auv_vm *vm, void (*out)(void *ud, const char *line), void *ud)
{
    for (int i = 0; i < vm->nfns; i++) {
        Buf b = {0};
        scr_disassemble_function(vm->fns[i], vm, &b);
        if (b.p) out(ud, b.p);
        scr_buf_free(&b);
    }
}

/* ------------------------------------------------------------ calls from the host */

static int sym_of(auv_vm *vm, const char *name) { return scr_sym_find(&vm->syms, name, strlen(name)); }

bool auv_vm_has_function(auv_vm *vm, const char *function, int argc)
{
    int s = sym_of(vm, function);
    return s >= 0 && scr_vm_find_function(vm, s, argc) != NULL;
}

int auv_vm_call(auv_vm *vm, const char *function, int argc, const auv_value *argv, auv_value *result)
{
    int s = sym_of(vm, function);
    Function *fn = s >= 0 ? scr_vm_find_function(vm, s, argc) : NULL;
    if (!fn) {
        if (vm->nframes == 0) scr_vm_error_reset(vm);
        scr_vm_error_add(vm, "no function '%s' with %d argument%s\n", function, argc, argc == 1 ? "" : "s");
        if (result) *result = auv_null();
        return AUV_ERR_NOTFOUND;
    }
    return scr_vm_call_function(vm, fn, auv_null(), argc, argv, result);
}

bool auv_vm_has_method(auv_vm *vm, auv_value object, const char *method, int argc)
{
    int s = sym_of(vm, method);
    if (s < 0) return false;
    if (object.type == AUV_OBJECT) return scr_class_find_method(AS_INST(object)->cls, s, argc) != NULL;
    if (object.type == AUV_NATIVE) {
        auv_native_type *t = AS_NATIVE(object)->type;
        for (int i = 0; i < t->nmethods; i++)
            if (t->methods[i].sym == s && (t->methods[i].arity == argc || t->methods[i].arity == -1)) return true;
    }
    return false;
}

int auv_vm_call_method(auv_vm *vm, auv_value object, const char *method, int argc, const auv_value *argv, auv_value *result)
{
    auv_value ignored;
    if (!result) result = &ignored;
    int s = sym_of(vm, method);
    bool found = false;
    int rc = s >= 0 ? scr_vm_invoke(vm, object, s, argc, argv, result, &found) : AUV_ERR_NOTFOUND;
    if (!found) {
        if (vm->nframes == 0) scr_vm_error_reset(vm);
        scr_vm_error_add(vm, "no method '%s' with %d argument%s on %s\n", method, argc, argc == 1 ? "" : "s", scr_val_type_name(object));
        *result = auv_null();
        return AUV_ERR_NOTFOUND;
    }
    return rc;
}

int auv_vm_new_object(auv_vm *vm, const char *type, int argc, const auv_value *argv, auv_value *out)
{
    *out = auv_null();
    int s = sym_of(vm, type);
    Class *c = s >= 0 ? scr_vm_find_class(vm, s) : NULL;
    if (vm->nframes == 0) scr_vm_error_reset(vm);
    if (!c) {
        scr_vm_error_add(vm, "no type '%s'\n", type);
        return AUV_ERR_NOTFOUND;
    }
    Method *m = scr_class_find_method(c, c->sym, argc);
    if (!m && (argc > 0 || scr_class_has_method_named(c, c->sym))) {
        scr_vm_error_add(vm, "no constructor of %s takes %d argument%s\n", type, argc, argc == 1 ? "" : "s");
        return AUV_ERR_NOTFOUND;
    }
    if (!scr_vm_enter_host(vm)) return AUV_ERR_RUNTIME;
    int rc = scr_vm_new_object_value(vm, c, m ? m->fn : c->init, argc, argv, out);
    scr_vm_leave_host(vm);
    return rc;
}

const char *auv_vm_type_name(auv_vm *vm, auv_value v)
{
    (void)vm;
    return scr_val_type_name(v);
}

static int member_slot(auv_vm *vm, auv_value object, const char *member, int *sym_out)
{
    int s = sym_of(vm, member);
    *sym_out = s;
    if (object.type != AUV_OBJECT || s < 0) return -1;
    return scr_class_find_field(AS_INST(object)->cls, s);
}

int auv_vm_get_member(auv_vm *vm, auv_value object, const char *member, auv_value *out)
{
    int s;
    int slot = member_slot(vm, object, member, &s);
    *out = auv_null();
    if (slot >= 0) {
        *out = AS_INST(object)->fields[slot];
        return AUV_OK;
    }
    if (object.type == AUV_NATIVE && s >= 0) {
        auv_native_type *t = AS_NATIVE(object)->type;
        for (int i = 0; i < t->nmembers; i++)
            if (t->members[i].sym == s) return t->members[i].get(vm, AS_NATIVE(object)->data, out);
    }
    if (object.type == AUV_VECTOR && member[0] && !member[1] && member[0] >= 'x' && member[0] <= 'z') {
        *out = auv_real(member[0] == 'x' ? object.u.n : member[0] == 'y' ? object.y : object.z);
        return AUV_OK;
    }
    scr_vm_error_reset(vm);
    scr_vm_error_add(vm, "%s has no member '%s'\n", scr_val_type_name(object), member);
    return AUV_ERR_NOTFOUND;
}

int auv_vm_set_member(auv_vm *vm, auv_value object, const char *member, auv_value value)
{
    int s;
    int slot = member_slot(vm, object, member, &s);
    if (slot >= 0) {
        AS_INST(object)->fields[slot] = value;
        return AUV_OK;
    }
    if (object.type == AUV_NATIVE && s >= 0) {
        auv_native_type *t = AS_NATIVE(object)->type;
        for (int i = 0; i < t->nmembers; i++)
            if (t->members[i].sym == s && t->members[i].set) return t->members[i].set(vm, AS_NATIVE(object)->data, value);
    }
    scr_vm_error_reset(vm);
    scr_vm_error_add(vm, "%s has no member '%s' that can be set\n", scr_val_type_name(object), member);
    return AUV_ERR_NOTFOUND;
}

int auv_vm_get_global(auv_vm *vm, const char *name, auv_value *out)
{
    int s = sym_of(vm, name);
    int g = s >= 0 ? scr_vm_find_global(vm, s) : -1;
    *out = g >= 0 ? vm->globals[g].v : auv_null();
    return g >= 0 ? AUV_OK : AUV_ERR_NOTFOUND;
}

int auv_vm_set_global(auv_vm *vm, const char *name, auv_value value)
{
    int s = sym_of(vm, name);
    int g = s >= 0 ? scr_vm_find_global(vm, s) : -1;
    if (g < 0 || vm->globals[g].is_const) return AUV_ERR_NOTFOUND;
    vm->globals[g].v = value;
    return AUV_OK;
}

int auv_vm_define_constant(auv_vm *vm, const char *name, auv_value value)
{
    int s = scr_sym_intern(&vm->syms, name, strlen(name));
    if (s < 0) return AUV_ERR_ARGS;
    int g = scr_vm_find_global(vm, s);
    if (g < 0) g = scr_vm_add_global(vm, s, "(built-in)", 0);
    if (g < 0) return AUV_ERR_ARGS;
    vm->globals[g].v = value;
    vm->globals[g].is_const = true;
    return AUV_OK;
}

int auv_vm_global_count(const auv_vm *vm) { return vm->nglobals; }
const char *auv_vm_global_name(const auv_vm *vm, int i) { return vm->syms.names[vm->globals[i].sym]; }
auv_value auv_vm_global_value(const auv_vm *vm, int i) { return vm->globals[i].v; }
const char *auv_vm_global_file(const auv_vm *vm, int i) { return vm->globals[i].file; }
int auv_vm_global_line(const auv_vm *vm, int i) { return vm->globals[i].line; }
bool auv_vm_global_is_constant(const auv_vm *vm, int i) { return vm->globals[i].is_const; }

/* ------------------------------------------------------------ handles and values */

auv_handle *auv_vm_hold(auv_vm *vm, auv_value v)
{
    auv_handle *h = calloc(1, sizeof *h);
    if (!h) return NULL;
    h->v = v;
    h->next = vm->handles;
    if (vm->handles) vm->handles->prev = h;
    vm->handles = h;
    return h;
}

auv_value auv_handle_value(const auv_handle *h) { return h ? h->v : auv_null(); }

void auv_vm_release(auv_vm *vm, auv_handle *h)
{
    if (!h) return;
    if (h->prev) h->prev->next = h->next;
    else vm->handles = h->next;
    if (h->next) h->next->prev = h->prev;
    free(h);
}

int auv_vm_string(auv_vm *vm, const char *text, size_t len, auv_value *out)
{
    ObjString *s = scr_vm_new_string(vm, text, len);
    if (!s) return AUV_ERR_RUNTIME;
    *out = val_obj(AUV_STRING, s);
    return AUV_OK;
}

const char *auv_value_string(auv_value v, size_t *len)
{
    if (v.type != AUV_STRING) return NULL;
    if (len) *len = AS_STR(v)->len;
    return AS_STR(v)->chars;
}

int auv_vm_list(auv_vm *vm, auv_value *out)
{
    ObjList *l = scr_vm_new_list(vm, 0);
    if (!l) return AUV_ERR_RUNTIME;
    *out = val_obj(AUV_LIST, l);
    return AUV_OK;
}

int auv_vm_list_add(auv_vm *vm, auv_value list, auv_value item)
{
    if (list.type != AUV_LIST) return AUV_ERR_ARGS;
    return scr_vm_list_push(vm, AS_LIST(list), item) ? AUV_OK : AUV_ERR_RUNTIME;
}

size_t auv_list_size(auv_value list) { return list.type == AUV_LIST ? AS_LIST(list)->count : 0; }

auv_value auv_list_get(auv_value list, size_t i)
{
    if (list.type != AUV_LIST || i >= AS_LIST(list)->count) return auv_null();
    return AS_LIST(list)->items[i];
}

int auv_vm_format(auv_vm *vm, auv_value v, char *buf, size_t len)
{
    Buf b = {0};
    int rc = scr_val_to_buf(vm, v, &b, false, 0);
    int n = (int)b.len;
    if (len) snprintf(buf, len, "%s", b.p ? b.p : "");
    scr_buf_free(&b);
    return rc == AUV_OK ? n : -1;
}

/* ------------------------------------------------------------ natives */

int auv_vm_register_function(auv_vm *vm, const char *name, int arity, auv_native_fn fn, void *ud)
{
    int s = scr_sym_intern(&vm->syms, name, strlen(name));
    if (s < 0 || !fn) return AUV_ERR_ARGS;
    for (int i = 0; i < vm->nnatives; i++)
        if (vm->natives[i].sym == s && vm->natives[i].arity == arity) {
            vm->natives[i].fn = fn;
            vm->natives[i].ud = ud;
            return AUV_OK;
        }
    if (vm->nnatives == vm->capnatives) {
        int cap = vm->capnatives ? vm->capnatives * 2 : 32;
        NativeFn *n = realloc(vm->natives, (size_t)cap * sizeof *n);
        if (!n) return AUV_ERR_ARGS;
        vm->natives = n;
        vm->capnatives = cap;
    }
    NativeFn *n = &vm->natives[vm->nnatives];
    memset(n, 0, sizeof *n);
    n->name = strdup(name);
    if (!n->name) return AUV_ERR_ARGS;
    n->sym = s;
    n->arity = arity;
    n->fn = fn;
    n->ud = ud;
    vm->nnatives++;
    return AUV_OK;
}

auv_native_type *auv_vm_register_type(auv_vm *vm, const char *name, size_t size, void (*finalize)(void *data))
{
    if (vm->ntypes == vm->captypes) {
        int cap = vm->captypes ? vm->captypes * 2 : 8;
        auv_native_type **t = realloc(vm->types, (size_t)cap * sizeof *t);
        if (!t) return NULL;
        vm->types = t;
        vm->captypes = cap;
    }
    auv_native_type *t = calloc(1, sizeof *t);
    if (!t) return NULL;
    t->vm = vm;
    t->name = strdup(name);
    t->size = size;
    t->finalize = finalize;
    if (!t->name) {
        free(t);
        return NULL;
    }
    vm->types[vm->ntypes++] = t;
    return t;
}

int auv_type_member(auv_native_type *t, const char *name, auv_getter_fn get, auv_setter_fn set)
{
    int s = scr_sym_intern(&t->vm->syms, name, strlen(name));
    NativeMember *m = realloc(t->members, ((size_t)t->nmembers + 1) * sizeof *m);
    if (s < 0 || !m || !get) return AUV_ERR_ARGS;
    t->members = m;
    t->members[t->nmembers].sym = s;
    t->members[t->nmembers].get = get;
    t->members[t->nmembers].set = set;
    t->nmembers++;
    return AUV_OK;
}

int auv_type_method(auv_native_type *t, const char *name, int arity, auv_native_fn fn, void *ud)
{
    int s = scr_sym_intern(&t->vm->syms, name, strlen(name));
    NativeMethod *m = realloc(t->methods, ((size_t)t->nmethods + 1) * sizeof *m);
    if (s < 0 || !m || !fn) return AUV_ERR_ARGS;
    t->methods = m;
    t->methods[t->nmethods].sym = s;
    t->methods[t->nmethods].arity = arity;
    t->methods[t->nmethods].fn = fn;
    t->methods[t->nmethods].ud = ud;
    t->nmethods++;
    return AUV_OK;
}

int auv_vm_new_native(auv_vm *vm, auv_native_type *t, auv_value *out, void **data)
{
    return auv_vm_new_native_holding(vm, t, 0, out, data);
}

int auv_vm_new_native_holding(auv_vm *vm, auv_native_type *t, size_t held, auv_value *out, void **data)
{
    size_t head = (sizeof(ObjNative) + 15) & ~(size_t)15;
    ObjNative *n = scr_vm_alloc_obj_holding(vm, OBJ_NATIVE, head + t->size, held);
    if (!n) return AUV_ERR_RUNTIME;
    n->type = t;
    n->data = (char *)n + head;
    memset(n->data, 0, t->size);
    *out = val_obj(AUV_NATIVE, n);
    if (data) *data = n->data;
    return AUV_OK;
}

void *auv_native_data(auv_value v, const auv_native_type *t)
{
    if (v.type != AUV_NATIVE || AS_NATIVE(v)->type != t) return NULL;
    return AS_NATIVE(v)->data;
}

/* ------------------------------------------------------------ configurations */

/* The message of the runtime error just raised, without place and stack. */
static void take_runtime_message(auv_vm *vm, char *out, size_t n)
{
    const char *e = auv_vm_error(vm);
    const char *m = strstr(e, "runtime error: ");
    m = m ? m + 15 : e;
    size_t len = strcspn(m, "\n");
    snprintf(out, n, "%.*s", (int)len, m);
    scr_vm_error_reset(vm);
}

static void define_key(auv_vm *vm, const char *section, const char *key, Value v, const char *file, int line)
{
    char full[512];
    snprintf(full, sizeof full, "%s.%s", section, key);
    int s = scr_sym_intern(&vm->syms, full, strlen(full));
    if (s < 0) return;
    int g = scr_vm_find_global(vm, s);
    if (g < 0) g = scr_vm_add_global(vm, s, file, line);
    if (g < 0) return;
    vm->globals[g].v = v;
    vm->globals[g].file = file;
    vm->globals[g].line = line;
}

static void eval_section(auv_vm *vm, const char *file, Node *sec, Diags *diags, Arena *arena)
{
    for (int k = 0; k < sec->n; k++) {
        Node *key = sec->items[k];
        if (!key->a) continue;
        Function *fn = NULL;
        Value v = auv_null();
        if (!key->flag && scr_compile_config_expr(vm, file, sec, key->a, diags, arena, &fn) == AUV_OK) {
            if (scr_vm_call_function(vm, fn, auv_null(), 0, NULL, &v) != AUV_OK) {
                char msg[1024];
                take_runtime_message(vm, msg, sizeof msg);
                scr_diag_add(diags, key->a->line, key->a->col, "%s", msg);
                v = auv_null();
            }
        }
        /* A key whose value failed is still defined, so later uses do not repeat the error. */
        define_key(vm, sec->name, key->name, v, file, key->line);
    }
}

/* Configuration diagnostics gather here: every evaluation starts a host call,
 * which clears the VM's error text. */
static void flush_diags(Buf *out, const char *file, Diags *d)
{
    scr_diags_sort(d);
    for (int i = 0; i < d->n; i++) scr_buf_printf(out, "%s:%d:%d: error: %s\n", file, d->v[i].line, d->v[i].col, d->v[i].msg);
}

static void set_error_text(auv_vm *vm, Buf *out)
{
    scr_vm_error_reset(vm);
    if (out->p) scr_vm_error_add(vm, "%s", out->p);
    scr_buf_free(out);
}

static int load_config(auv_vm *vm, const char *path, const char *text, int depth, Buf *out)
{
    const char *file = keep_name(vm, path);
    Arena arena = {0};
    Diags diags = {0};
    int errors = 0;
    Node *root = scr_parse_config(text, &arena, &diags);
    for (int i = 0; root && i < root->n; i++) {
        Node *item = root->items[i];
        if (item->kind == N_INCLUDE) {
            /* Relative to the including file's folder. */
            char inc[4096];
            const char *slash = strrchr(path, '/');
            if (item->str[0] == '/' || !slash) snprintf(inc, sizeof inc, "%s", item->str);
            else snprintf(inc, sizeof inc, "%.*s/%s", (int)(slash - path), path, item->str);
            if (depth >= 16) {
                scr_diag_add(&diags, item->line, item->col, "include \"%s\": includes nested too deep (an include cycle?)", item->str);
                continue;
            }
            char *src = read_file(inc, NULL);
            if (!src) {
                scr_diag_add(&diags, item->line, item->col, "include \"%s\": cannot read %s: %s", item->str, inc, strerror(errno ? errno : EIO));
                continue;
            }
            /* Diagnostics so far come first, then the included file's. */
            flush_diags(out, file, &diags);
            errors += diags.n;
            scr_diags_free(&diags);
            errors += load_config(vm, inc, src, depth + 1, out);
            free(src);
        } else if (item->kind == N_SECTION && item->name) {
            eval_section(vm, file, item, &diags, &arena);
        }
    }
    flush_diags(out, file, &diags);
    errors += diags.n;
    scr_diags_free(&diags);
    scr_arena_free(&arena);
    return errors;
}

int auv_vm_load_config(auv_vm *vm, const char *path, const char *text)
{
    scr_vm_error_reset(vm);
    char *owned = NULL;
    if (!text) {
        owned = read_file(path, NULL);
        if (!owned) {
            scr_vm_error_add(vm, "%s: error: cannot read the file: %s\n", path, strerror(errno ? errno : EIO));
            return AUV_ERR_IO;
        }
        text = owned;
    }
    Buf out = {0};
    int errors = load_config(vm, path, text, 0, &out);
    set_error_text(vm, &out);
    free(owned);
    return errors ? AUV_ERR_COMPILE : AUV_OK;
}

int auv_vm_config_override(auv_vm *vm, const char *text)
{
    scr_vm_error_reset(vm);
    const char *file = keep_name(vm, "--set");
    Arena arena = {0};
    Diags diags = {0};
    Node *root = scr_parse_override(text, &arena, &diags);
    if (root && root->n == 1 && root->items[0]->n == 1 && !diags.n) eval_section(vm, file, root->items[0], &diags, &arena);
    int errors = diags.n;
    Buf out = {0};
    flush_diags(&out, file, &diags);
    set_error_text(vm, &out);
    scr_diags_free(&diags);
    scr_arena_free(&arena);
    return errors ? AUV_ERR_COMPILE : AUV_OK;
}
