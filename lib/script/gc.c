/* The heap: allocation under the memory cap and a mark-and-sweep collector.
 * Roots are the live registers of every frame, the globals, the constants of
 * every function, the host's handles and the temporary roots of C code. */
#include "script/core.h"

#include <stdlib.h>

#define GC_FIRST (1u << 20)

static bool make_room(auv_vm *vm, size_t size)
{
    if (vm->bytes + size > vm->next_gc && !vm->gc_off) {
        scr_vm_collect(vm);
        vm->next_gc = vm->bytes * 2 > GC_FIRST ? vm->bytes * 2 : GC_FIRST;
    }
    if (vm->bytes + size > vm->limit && !vm->gc_off) scr_vm_collect(vm);
    return vm->bytes + size <= vm->limit;
}

bool scr_vm_reserve(auv_vm *vm, size_t more)
{
    if (!make_room(vm, more)) return false;
    vm->bytes += more;
    return true;
}

void scr_vm_unreserve(auv_vm *vm, size_t less) { vm->bytes -= less < vm->bytes ? less : vm->bytes; }

void *scr_vm_alloc_obj_holding(auv_vm *vm, ObjKind kind, size_t size, size_t held)
{
    if (held > UINT32_MAX - size || !make_room(vm, size + held)) return NULL;
    Obj *o = malloc(size);
    if (!o) return NULL;
    o->kind = (uint8_t)kind;
    o->marked = 0;
    o->size = (uint32_t)(size + held);
    o->next = vm->objects;
    vm->objects = o;
    vm->bytes += size + held;
    return o;
}

void *scr_vm_alloc_obj(auv_vm *vm, ObjKind kind, size_t size) { return scr_vm_alloc_obj_holding(vm, kind, size, 0); }

ObjString *scr_vm_new_string(auv_vm *vm, const char *s, size_t len)
{
    if (len > 0x7fffffffu) return NULL;
    ObjString *str = scr_vm_alloc_obj(vm, OBJ_STRING, sizeof(ObjString) + len + 1);
    if (!str) return NULL;
    str->len = (uint32_t)len;
    if (len) memcpy(str->chars, s, len);
    str->chars[len] = '\0';
    str->hash = scr_hash_bytes(str->chars, len);
    return str;
}

ObjList *scr_vm_new_list(auv_vm *vm, uint32_t cap)
{
    ObjList *l = scr_vm_alloc_obj(vm, OBJ_LIST, sizeof(ObjList));
    if (!l) return NULL;
    l->count = 0;
    l->cap = 0;
    l->items = NULL;
    if (cap) {
        Value keep = val_obj(AUV_LIST, l);
        vm_push_root(vm, &keep);
        bool ok = scr_vm_reserve(vm, cap * sizeof(Value));
        vm_pop_root(vm);
        if (!ok) return NULL;
        l->items = malloc(cap * sizeof(Value));
        if (!l->items) {
            scr_vm_unreserve(vm, cap * sizeof(Value));
            return NULL;
        }
        l->cap = cap;
    }
    return l;
}

bool scr_vm_list_push(auv_vm *vm, ObjList *l, Value v)
{
    if (l->count == l->cap) {
        uint32_t cap = l->cap ? l->cap * 2 : 8;
        if (cap < l->cap) return false;
        Value keep = val_obj(AUV_LIST, l), item = v;
        vm_push_root(vm, &keep);
        vm_push_root(vm, &item);
        bool ok = scr_vm_reserve(vm, (size_t)(cap - l->cap) * sizeof(Value));
        vm_pop_root(vm);
        vm_pop_root(vm);
        if (!ok) return false;
        Value *items = realloc(l->items, (size_t)cap * sizeof(Value));
        if (!items) {
            scr_vm_unreserve(vm, (size_t)(cap - l->cap) * sizeof(Value));
            return false;
        }
        l->items = items;
        l->cap = cap;
        v = item;
    }
    l->items[l->count++] = v;
    return true;
}

ObjInstance *scr_vm_new_instance(auv_vm *vm, Class *c)
{
    ObjInstance *o = scr_vm_alloc_obj(vm, OBJ_INSTANCE, sizeof(ObjInstance) + (size_t)c->nfields * sizeof(Value));
    if (!o) return NULL;
    o->cls = c;
    memcpy(o->fields, c->field_defaults, (size_t)c->nfields * sizeof(Value));
    return o;
}

/* ------------------------------------------------------------ collection */

static void mark_obj(auv_vm *vm, Obj *o)
{
    if (!o || o->marked) return;
    o->marked = 1;
    if (o->kind == OBJ_STRING || o->kind == OBJ_NATIVE) return;
    if (vm->ngray == vm->capgray) {
        int cap = vm->capgray ? vm->capgray * 2 : 256;
        Obj **g = realloc(vm->gray, (size_t)cap * sizeof *g);
        if (!g) { /* cannot grow the gray stack: mark recursively instead */
            if (o->kind == OBJ_LIST) {
                ObjList *l = (ObjList *)o;
                for (uint32_t i = 0; i < l->count; i++)
                    if (IS_HEAP(l->items[i])) mark_obj(vm, l->items[i].u.o);
            } else {
                ObjInstance *in = (ObjInstance *)o;
                for (int i = 0; i < in->cls->nfields; i++)
                    if (IS_HEAP(in->fields[i])) mark_obj(vm, in->fields[i].u.o);
            }
            return;
        }
        vm->gray = g;
        vm->capgray = cap;
    }
    vm->gray[vm->ngray++] = o;
}

static void mark_val(auv_vm *vm, Value v)
{
    if (IS_HEAP(v)) mark_obj(vm, v.u.o);
}

static void mark_roots(auv_vm *vm)
{
    Value *top = vm->stack;
    for (int i = 0; i < vm->nframes; i++) {
        Value *t = vm->frames[i].base + vm->frames[i].fn->nregs;
        if (t > top) top = t;
    }
    for (Value *v = vm->stack; v < top; v++) mark_val(vm, *v);
    /* Registers above the live frames may hold values of returned calls: they
     * are dead, and cleared so that a later frame never sees a freed object. */
    for (Value *v = top; v < vm->stack_end; v++) v->type = AUV_NULL;
    for (int i = 0; i < vm->nglobals; i++) mark_val(vm, vm->globals[i].v);
    for (int i = 0; i < vm->nfns; i++)
        for (int k = 0; k < vm->fns[i]->nconsts; k++) mark_val(vm, vm->fns[i]->consts[k]);
    for (int i = 0; i < vm->nclasses; i++)
        for (int k = 0; k < vm->classes[i]->nfields; k++) mark_val(vm, vm->classes[i]->field_defaults[k]);
    for (auv_handle *h = vm->handles; h; h = h->next) mark_val(vm, h->v);
    for (int i = 0; i < vm->ntemp; i++) mark_val(vm, *vm->temp_roots[i]);
}

static void free_obj(auv_vm *vm, Obj *o)
{
    vm->bytes -= o->size < vm->bytes ? o->size : vm->bytes;
    if (o->kind == OBJ_LIST) {
        ObjList *l = (ObjList *)o;
        scr_vm_unreserve(vm, (size_t)l->cap * sizeof(Value));
        free(l->items);
    } else if (o->kind == OBJ_NATIVE) {
        ObjNative *n = (ObjNative *)o;
        if (n->type->finalize) n->type->finalize(n->data);
    }
    free(o);
}

void scr_vm_collect(auv_vm *vm)
{
    mark_roots(vm);
    while (vm->ngray) {
        Obj *o = vm->gray[--vm->ngray];
        if (o->kind == OBJ_LIST) {
            ObjList *l = (ObjList *)o;
            for (uint32_t i = 0; i < l->count; i++) mark_val(vm, l->items[i]);
        } else if (o->kind == OBJ_INSTANCE) {
            ObjInstance *in = (ObjInstance *)o;
            for (int i = 0; i < in->cls->nfields; i++) mark_val(vm, in->fields[i]);
        }
    }
    Obj **p = &vm->objects;
    while (*p) {
        Obj *o = *p;
        if (o->marked) {
            o->marked = 0;
            p = &o->next;
        } else {
            *p = o->next;
            free_obj(vm, o);
        }
    }
}

void scr_vm_free_objects(auv_vm *vm)
{
    while (vm->objects) {
        Obj *n = vm->objects->next;
        free_obj(vm, vm->objects);
        vm->objects = n;
    }
    free(vm->gray);
    vm->gray = NULL;
    vm->ngray = vm->capgray = 0;
}
