/* The compiler: syntax tree to register-VM code.
 *
 * Two passes over a script: the first declares every global, function, class,
 * member and method (so code may use what is declared further down), the
 * second compiles the bodies. Registers: R[0] is `this`, then the parameters,
 * then the function's locals (function-scoped, created by their first
 * assignment), then temporaries. Names are resolved here, once: a local or
 * parameter, a member of `this`, a global, a built-in constant. Every error is
 * recorded and compilation goes on. */
#include "script/ast.h"
#include "script/core.h"

#include <math.h>
#include <stdlib.h>

#define MAX_REGS 250
#define MAX_LOCALS 200

typedef struct JumpList {
    int *at;
    int n, cap;
} JumpList;

typedef struct Loop {
    struct Loop *outer;
    JumpList breaks, conts;
} Loop;

typedef struct Local {
    const char *name;
    int reg;
} Local;

typedef struct FnState {
    Function *fn;
    uint32_t *code;
    int *lines;
    int ncode, capcode;
    Value *consts;
    int nconsts, capconsts;
    Cache *caches;
    int ncaches, capcaches;
    Local locals[MAX_LOCALS];
    int nlocals;
    int localtop, nextreg, maxreg;
    Class *cls;
    bool is_ctor;
    Loop *loop;
    int line;
    bool too_many_consts;
} FnState;

typedef struct Comp {
    auv_vm *vm;
    const char *file;
    Diags *diags;
    FnState *fs;
    bool config;
    const char *section;
    const Node *section_node; /* the section being evaluated, for "defined below" */
    Arena *arena;
} Comp;

/* ------------------------------------------------------------ errors and suggestions */

#define ERR(c, n, ...) scr_diag_add((c)->diags, (n)->line, (n)->col, __VA_ARGS__)

static int edit_distance(const char *a, const char *b)
{
    size_t la = strlen(a), lb = strlen(b);
    if (la > 40 || lb > 40) return 99;
    int d[41][41];
    for (size_t i = 0; i <= la; i++) d[i][0] = (int)i;
    for (size_t j = 0; j <= lb; j++) d[0][j] = (int)j;
    for (size_t i = 1; i <= la; i++)
        for (size_t j = 1; j <= lb; j++) {
            int cost = a[i - 1] != b[j - 1];
            int best = d[i - 1][j] + 1;
            if (d[i][j - 1] + 1 < best) best = d[i][j - 1] + 1;
            if (d[i - 1][j - 1] + cost < best) best = d[i - 1][j - 1] + cost;
            if (i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1] && d[i - 2][j - 2] + 1 < best)
                best = d[i - 2][j - 2] + 1;
            d[i][j] = best;
        }
    return d[la][lb];
}

typedef struct Suggest {
    const char *name;
    const char *best;
    int dist;
} Suggest;

static void suggest(Suggest *s, const char *candidate)
{
    if (!candidate || !*candidate || strcmp(candidate, s->name) == 0) return;
    int d = edit_distance(s->name, candidate);
    int len = (int)strlen(s->name);
    int limit = len <= 3 ? 1 : len <= 6 ? 2 : 3;
    if (limit >= len) limit = len - 1; /* a one-letter name is close to every other */
    if (d <= limit && (!s->best || d < s->dist)) {
        s->best = candidate;
        s->dist = d;
    }
}

static void hint_text(const Suggest *s, char *out, size_t n)
{
    if (s->best) snprintf(out, n, " (did you mean '%s'?)", s->best);
    else out[0] = '\0';
}

/* ------------------------------------------------------------ emission */

static void *grow(void *p, int *cap, int need, size_t elem)
{
    if (need <= *cap) return p;
    int c = *cap ? *cap : 32;
    while (c < need) c *= 2;
    void *q = realloc(p, (size_t)c * elem);
    if (!q) return NULL;
    *cap = c;
    return q;
}

static int emit(Comp *c, uint32_t word)
{
    FnState *fs = c->fs;
    int cap = fs->capcode;
    uint32_t *code = grow(fs->code, &cap, fs->ncode + 1, sizeof *code);
    if (!code) return fs->ncode;
    fs->code = code;
    int cap2 = fs->capcode;
    int *lines = grow(fs->lines, &cap2, fs->ncode + 1, sizeof *lines);
    if (!lines) return fs->ncode;
    fs->lines = lines;
    fs->capcode = cap;
    fs->code[fs->ncode] = word;
    fs->lines[fs->ncode] = fs->line;
    return fs->ncode++;
}

static int emit_abc(Comp *c, int op, int a, int b, int cc) { return emit(c, INS_ABC(op, a, b, cc)); }
static int emit_abx(Comp *c, int op, int a, int bx) { return emit(c, INS_ABX(op, a, bx)); }

static int add_const(Comp *c, Value v)
{
    FnState *fs = c->fs;
    for (int i = 0; i < fs->nconsts; i++)
        if (fs->consts[i].type == v.type && scr_val_equal(fs->consts[i], v) &&
            (v.type != AUV_REAL || signbit(v.u.n) == signbit(fs->consts[i].u.n)))
            return i;
    if (fs->nconsts >= 65535) { /* LOADK's operand is 16 bits */
        fs->too_many_consts = true;
        return 0;
    }
    Value *k = grow(fs->consts, &fs->capconsts, fs->nconsts + 1, sizeof *k);
    if (!k) return 0;
    fs->consts = k;
    fs->consts[fs->nconsts] = v;
    return fs->nconsts++;
}

static int const_real(Comp *c, double n) { return add_const(c, auv_real(n)); }

static int const_string(Comp *c, const Node *e, const char *s, size_t len)
{
    ObjString *str = scr_vm_new_string(c->vm, s, len);
    if (!str) {
        ERR(c, e, "out of memory for a string constant");
        return 0;
    }
    return add_const(c, val_obj(AUV_STRING, str));
}

static int add_cache(Comp *c, int sym, int nargs, int builtin)
{
    FnState *fs = c->fs;
    Cache *k = grow(fs->caches, &fs->capcaches, fs->ncaches + 1, sizeof *k);
    if (!k) return 0;
    fs->caches = k;
    Cache *e = &fs->caches[fs->ncaches];
    memset(e, 0, sizeof *e);
    e->sym = sym;
    e->nargs = nargs;
    e->builtin = builtin;
    e->slot = -1;
    return fs->ncaches++;
}

static int alloc_reg(Comp *c, const Node *at)
{
    FnState *fs = c->fs;
    int r = fs->nextreg++;
    if (r >= MAX_REGS) {
        if (at) ERR(c, at, "this function is too complex (more than %d registers); split it into smaller functions", MAX_REGS);
        fs->nextreg = fs->localtop < MAX_REGS - 20 ? fs->localtop : MAX_REGS - 20;
        return MAX_REGS - 1;
    }
    if (r > fs->maxreg) fs->maxreg = r;
    return r;
}

static int sym(Comp *c, const char *name)
{
    if (!name) name = ""; /* a declaration the parser could not finish */
    return scr_sym_intern(&c->vm->syms, name, strlen(name));
}

/* Jumps: JMP/JF/JT carry their offset in sBx, the compare-and-jump forms in the next word. */
static bool is_fused_jump(uint32_t ins) { return INS_OP(ins) >= OP_JLT && INS_OP(ins) <= OP_JNEK; }

static int jump_list_add(JumpList *l, int at)
{
    int *v = grow(l->at, &l->cap, l->n + 1, sizeof *v);
    if (!v) return -1;
    l->at = v;
    l->at[l->n++] = at;
    return 0;
}

static void patch_jump(Comp *c, int at, int target, const Node *where)
{
    FnState *fs = c->fs;
    uint32_t ins = fs->code[at];
    if (is_fused_jump(ins)) {
        fs->code[at + 1] = (uint32_t)(int32_t)(target - (at + 2));
        return;
    }
    int off = target - (at + 1);
    if (off < -SBX_BIAS || off >= SBX_BIAS) {
        ERR(c, where, "this function is too long for a jump; split it into smaller functions");
        return;
    }
    fs->code[at] = (ins & 0xffffu) | ((uint32_t)(off + SBX_BIAS) << 16);
}

static void patch_list(Comp *c, JumpList *l, int target, const Node *where)
{
    for (int i = 0; i < l->n; i++) patch_jump(c, l->at[i], target, where);
    free(l->at);
    l->at = NULL;
    l->n = l->cap = 0;
}

static int emit_jump(Comp *c, int op, int a) { return emit_abx(c, op, a, SBX_BIAS); }

/* ------------------------------------------------------------ names */

typedef enum { NAME_NONE, NAME_LOCAL, NAME_MEMBER, NAME_GLOBAL } NameKind;

static int find_local(FnState *fs, const char *name)
{
    for (int i = fs->nlocals - 1; i >= 0; i--)
        if (strcmp(fs->locals[i].name, name) == 0) return fs->locals[i].reg;
    return -1;
}

static int config_global(Comp *c, const char *section, const char *key)
{
    char full[256];
    snprintf(full, sizeof full, "%s.%s", section, key);
    int s = scr_sym_find(&c->vm->syms, full, strlen(full));
    return s < 0 ? -1 : scr_vm_find_global(c->vm, s);
}

static NameKind resolve(Comp *c, const char *name, int *index)
{
    FnState *fs = c->fs;
    int r = find_local(fs, name);
    if (r >= 0) {
        *index = r;
        return NAME_LOCAL;
    }
    if (c->config) {
        int g = config_global(c, c->section, name);
        if (g >= 0) {
            *index = g;
            return NAME_GLOBAL;
        }
        int s = scr_sym_find(&c->vm->syms, name, strlen(name));
        g = s < 0 ? -1 : scr_vm_find_global(c->vm, s);
        if (g >= 0 && c->vm->globals[g].is_const) {
            *index = g;
            return NAME_GLOBAL;
        }
        return NAME_NONE;
    }
    int s = sym(c, name);
    if (fs->cls) {
        int f = scr_class_find_field(fs->cls, s);
        if (f >= 0) {
            *index = f;
            return NAME_MEMBER;
        }
    }
    int g = scr_vm_find_global(c->vm, s);
    if (g >= 0) {
        *index = g;
        return NAME_GLOBAL;
    }
    return NAME_NONE;
}

static void undefined_name(Comp *c, const Node *e)
{
    Suggest s = {e->name, NULL, 0};
    FnState *fs = c->fs;
    for (int i = 0; i < fs->nlocals; i++) suggest(&s, fs->locals[i].name);
    if (fs->cls)
        for (int i = 0; i < fs->cls->nfields; i++) suggest(&s, c->vm->syms.names[fs->cls->field_syms[i]]);
    char hint[128];
    if (c->config) {
        size_t sl = strlen(c->section);
        for (int i = 0; i < c->vm->nglobals; i++) {
            const char *g = c->vm->syms.names[c->vm->globals[i].sym];
            if (strncmp(g, c->section, sl) == 0 && g[sl] == '.') suggest(&s, g + sl + 1);
            else if (c->vm->globals[i].is_const) suggest(&s, g);
        }
        hint_text(&s, hint, sizeof hint);
        for (int i = 0; c->section_node && i < c->section_node->n; i++) {
            const Node *k = c->section_node->items[i];
            if (k->name && strcmp(k->name, e->name) == 0 && (k->line > e->line || (k->line == e->line && k->col > e->col))) {
                ERR(c, e, "'%s' is used before it is defined (at line %d): a key can use only the keys above it", e->name, k->line);
                return;
            }
        }
        ERR(c, e, "undefined name '%s' (not a key defined above in section '%s', nor a constant)%s", e->name, c->section, hint);
        return;
    }
    for (int i = 0; i < c->vm->nglobals; i++) suggest(&s, c->vm->syms.names[c->vm->globals[i].sym]);
    hint_text(&s, hint, sizeof hint);
    ERR(c, e, "undefined name '%s'%s", e->name, hint);
}

static int declare_local(Comp *c, const char *name, int reg, const Node *at)
{
    FnState *fs = c->fs;
    if (fs->nlocals >= MAX_LOCALS) {
        ERR(c, at, "too many local variables in this function (at most %d)", MAX_LOCALS);
        return reg;
    }
    fs->locals[fs->nlocals].name = name;
    fs->locals[fs->nlocals].reg = reg;
    fs->nlocals++;
    return reg;
}

/* A register for a new local: the first above the existing locals. Only called
 * at the start of a statement, when no temporaries are live. */
static int new_local_reg(Comp *c, const Node *at)
{
    FnState *fs = c->fs;
    if (fs->nextreg != fs->localtop) { /* should not happen; stay correct anyway */
        return alloc_reg(c, at);
    }
    int r = alloc_reg(c, at);
    fs->localtop = fs->nextreg;
    return r;
}

/* ------------------------------------------------------------ expressions */

static void expr_to(Comp *c, Node *e, int dst);
static void cond_jump(Comp *c, Node *e, bool when, JumpList *out);

static void set_line(Comp *c, const Node *e)
{
    if (e && e->line) c->fs->line = e->line;
}

/* A register holding e's value: a local's own register, or a new temporary. */
static int expr_any(Comp *c, Node *e)
{
    if (!e) return alloc_reg(c, NULL);
    if (e->kind == N_NAME) {
        int r = find_local(c->fs, e->name);
        if (r >= 0) return r;
    }
    if (e->kind == N_THIS && c->fs->cls && !c->config) return 0;
    int r = alloc_reg(c, e);
    expr_to(c, e, r);
    return r;
}

static bool small_const(Comp *c, Node *e, int *k)
{
    if (e->kind == N_NUM) *k = const_real(c, e->num);
    else if (e->kind == N_STR) *k = const_string(c, e, e->str, e->slen);
    else return false;
    return *k <= 255;
}

static int arith_op(TokKind op)
{
    switch (op) {
    case TK_PLUS: case TK_PLUSEQ: return OP_ADD;
    case TK_MINUS: case TK_MINUSEQ: return OP_SUB;
    case TK_STAR: case TK_STAREQ: return OP_MUL;
    case TK_SLASH: case TK_SLASHEQ: return OP_DIV;
    case TK_PERCENT: return OP_MOD;
    default: return -1;
    }
}

static void binary_to(Comp *c, TokKind op, Node *a, Node *b, int dst, const Node *at)
{
    int save = c->fs->nextreg;
    int aop = arith_op(op);
    int k;
    if (aop >= 0) {
        if (a->kind == N_NUM && b->kind == N_NUM) { /* fold constants */
            double x = a->num, y = b->num, r = 0;
            switch (aop) {
            case OP_ADD: r = x + y; break;
            case OP_SUB: r = x - y; break;
            case OP_MUL: r = x * y; break;
            case OP_DIV: r = x / y; break;
            default: r = fmod(x, y); break;
            }
            emit_abx(c, OP_LOADK, dst, const_real(c, r));
            return;
        }
        int member;
        if (aop == OP_ADD && a->kind == N_NAME && b->kind == N_NUM && resolve(c, a->name, &member) == NAME_MEMBER &&
            small_const(c, b, &k)) { /* count + 1 */
            set_line(c, at);
            emit_abc(c, OP_GETMADDK, dst, member, k);
        } else if (small_const(c, b, &k)) {
            int ra = expr_any(c, a);
            set_line(c, at);
            emit_abc(c, aop - OP_ADD + OP_ADDK, dst, ra, k);
        } else if (small_const(c, a, &k)) {
            int rb = expr_any(c, b);
            set_line(c, at);
            emit_abc(c, aop - OP_ADD + OP_KADD, dst, rb, k);
        } else {
            int ra = expr_any(c, a);
            int rb = expr_any(c, b);
            set_line(c, at);
            emit_abc(c, aop, dst, ra, rb);
        }
        c->fs->nextreg = save;
        return;
    }
    int ra = expr_any(c, a);
    int rb = expr_any(c, b);
    set_line(c, at);
    switch (op) {
    case TK_EQ: emit_abc(c, OP_EQ, dst, ra, rb); break;
    case TK_NE: emit_abc(c, OP_NE, dst, ra, rb); break;
    case TK_LT: emit_abc(c, OP_LT, dst, ra, rb); break;
    case TK_LE: emit_abc(c, OP_LE, dst, ra, rb); break;
    case TK_GT: emit_abc(c, OP_LT, dst, rb, ra); break;
    case TK_GE: emit_abc(c, OP_LE, dst, rb, ra); break;
    default: break;
    }
    c->fs->nextreg = save;
}

static int builtin_arity(int id)
{
    switch (id) {
    case BM_DOT: case BM_CROSS: case BM_ADD: case BM_REMOVE: return 1;
    case BM_SUBSTR: return 2;
    default: return 0;
    }
}

static bool any_class_has_method(Comp *c, int s)
{
    for (int i = 0; i < c->vm->nclasses; i++)
        if (scr_class_has_method_named(c->vm->classes[i], s)) return true;
    for (int i = 0; i < c->vm->ntypes; i++)
        for (int m = 0; m < c->vm->types[i]->nmethods; m++)
            if (c->vm->types[i]->methods[m].sym == s) return true;
    return false;
}

static void arity_list(const Class *c, int s, char *out, size_t n, bool *any)
{
    size_t len = 0;
    out[0] = '\0';
    *any = false;
    for (int i = 0; i < c->nmethods; i++)
        if (c->methods[i].sym == s && len + 8 < n) {
            len += (size_t)snprintf(out + len, n - len, "%s%d", *any ? ", " : "", c->methods[i].arity);
            *any = true;
        }
}

/* Compiles arguments into base+1.. and returns their count. */
static int arguments(Comp *c, Node *call, int base)
{
    for (int i = 0; i < call->n; i++) {
        int r = alloc_reg(c, call->items[i]);
        (void)base;
        expr_to(c, call->items[i], r);
    }
    return call->n;
}

/* A call of one of this class's methods, known at compile time: `this` (R0) goes
 * in R[base] as the receiver, the arguments after it, and the call names the
 * method's function directly. */
static void this_method_call(Comp *c, Node *e, int base, const Method *m)
{
    emit_abc(c, OP_MOVE, base, 0, 0);
    int nargs = arguments(c, e, base);
    set_line(c, e);
    emit_abc(c, OP_CALL, base, nargs, 0);
    emit(c, (uint32_t)m->fn->index);
}

/* A bare call name(args), result in base (a fresh top register). */
static void call_to(Comp *c, Node *e, int base)
{
    auv_vm *vm = c->vm;
    FnState *fs = c->fs;
    int s = sym(c, e->name);
    int nargs = e->n;
    if (nargs > 200) {
        ERR(c, e, "too many arguments (at most 200)");
        return;
    }
    if (c->config) {
        int ni = scr_vm_find_native(vm, s, nargs);
        if (ni >= 0 && vm->natives[ni].pure) {
            arguments(c, e, base);
            set_line(c, e);
            emit_abc(c, OP_CALLN, base, nargs, 0);
            emit(c, (uint32_t)ni);
        } else if (ni >= 0 || scr_vm_find_native(vm, s, -2) >= 0) {
            ERR(c, e, "'%s' cannot be called in a configuration: a configuration has no side effects", e->name);
        } else {
            ERR(c, e, "undefined function '%s' (a configuration may call the math built-ins: sqrt, sin, min, ...)", e->name);
        }
        return;
    }
    bool method_named = false;
    if (fs->cls) {
        Method *m = scr_class_find_method(fs->cls, s, nargs);
        if (m) {
            this_method_call(c, e, base, m);
            return;
        }
        method_named = scr_class_has_method_named(fs->cls, s);
    }
    Function *f = scr_vm_find_function(vm, s, nargs);
    if (f) {
        /* A function has no `this`: R[base] is left as it is (it holds a live value
         * of this frame, so the collector may scan it safely). */
        arguments(c, e, base);
        set_line(c, e);
        emit_abc(c, OP_CALL, base, nargs, 0);
        emit(c, (uint32_t)f->index);
        return;
    }
    int ni = scr_vm_find_native(vm, s, nargs);
    if (ni >= 0) {
        arguments(c, e, base);
        set_line(c, e);
        emit_abc(c, OP_CALLN, base, nargs, 0);
        emit(c, (uint32_t)ni);
        return;
    }
    /* Not found: say what exists under that name, or what is close. */
    char arities[128];
    size_t len = 0;
    arities[0] = '\0';
    bool any = false;
    for (int i = 0; i < vm->nfns; i++)
        if (!vm->fns[i]->cls && strcmp(vm->fns[i]->name, e->name) == 0 && len + 8 < sizeof arities) {
            len += (size_t)snprintf(arities + len, sizeof arities - len, "%s%d", any ? ", " : "", vm->fns[i]->arity);
            any = true;
        }
    int nat = scr_vm_find_native(vm, s, -2);
    if (method_named) {
        char ml[128];
        bool many;
        arity_list(fs->cls, s, ml, sizeof ml, &many);
        ERR(c, e, "no method '%s' with %d argument%s in %s (it takes %s)", e->name, nargs, nargs == 1 ? "" : "s", fs->cls->name, ml);
    } else if (any) {
        ERR(c, e, "no function '%s' with %d argument%s (it takes %s)", e->name, nargs, nargs == 1 ? "" : "s", arities);
    } else if (nat >= 0) {
        ERR(c, e, "'%s' takes %d argument%s, not %d", e->name, vm->natives[nat].arity, vm->natives[nat].arity == 1 ? "" : "s", nargs);
    } else if (scr_vm_find_class(vm, s)) {
        ERR(c, e, "'%s' is a type: create one with 'new %s(...)'", e->name, e->name);
    } else {
        Suggest sg = {e->name, NULL, 0};
        for (int i = 0; i < vm->nfns; i++)
            if (!vm->fns[i]->cls || vm->fns[i]->cls == fs->cls) {
                const char *n = vm->fns[i]->name;
                const char *dot = strchr(n, '.');
                suggest(&sg, dot ? dot + 1 : n);
            }
        for (int i = 0; i < vm->nnatives; i++) suggest(&sg, vm->natives[i].name);
        char hint[128];
        hint_text(&sg, hint, sizeof hint);
        ERR(c, e, "undefined function '%s'%s", e->name, hint);
    }
}

static void mcall_to(Comp *c, Node *e, int base)
{
    FnState *fs = c->fs;
    int s = sym(c, e->name);
    int nargs = e->n;
    int bid = scr_builtin_method_id(e->name);
    if (nargs > 200) {
        ERR(c, e, "too many arguments (at most 200)");
        return;
    }
    if (c->config) {
        if (bid < 0 || bid == BM_ADD || bid == BM_REMOVE) {
            ERR(c, e, "method '%s' cannot be called in a configuration (only abs, norm, dot, cross, size, length, substr)", e->name);
            return;
        }
    }
    if (e->a->kind == N_THIS && fs->cls && !c->config) {
        Method *m = scr_class_find_method(fs->cls, s, nargs);
        if (m) {
            this_method_call(c, e, base, m);
            return;
        }
    }
    if (!any_class_has_method(c, s)) {
        if (bid < 0) {
            Suggest sg = {e->name, NULL, 0};
            static const char *const builtins[] = {"abs", "norm", "dot", "cross", "size", "add", "remove", "length", "substr", "toString"};
            for (size_t i = 0; i < sizeof builtins / sizeof builtins[0]; i++) suggest(&sg, builtins[i]);
            for (int i = 0; i < c->vm->nclasses; i++)
                for (int m = 0; m < c->vm->classes[i]->nmethods; m++)
                    suggest(&sg, c->vm->syms.names[c->vm->classes[i]->methods[m].sym]);
            char hint[128];
            hint_text(&sg, hint, sizeof hint);
            ERR(c, e, "no type has a method '%s'%s", e->name, hint);
            return;
        }
        if (builtin_arity(bid) != nargs) {
            static const char *const owner[] = {"vector", "vector", "vector", "vector", "list", "list", "list", "string", "string"};
            ERR(c, e, "no method '%s' with %d argument%s on %s (%s() takes %d)", e->name, nargs, nargs == 1 ? "" : "s", owner[bid],
                e->name, builtin_arity(bid));
            return;
        }
    }
    expr_to(c, e->a, base);
    arguments(c, e, base);
    set_line(c, e);
    emit_abc(c, OP_CALLM, base, nargs, 0);
    emit(c, (uint32_t)add_cache(c, s, nargs, bid));
}

static int vector_component(const char *name)
{
    if (name[0] && !name[1]) {
        if (name[0] == 'x') return 0;
        if (name[0] == 'y') return 1;
        if (name[0] == 'z') return 2;
    }
    return -1;
}

static void new_to(Comp *c, Node *e, int base)
{
    auv_vm *vm = c->vm;
    if (c->config) {
        ERR(c, e, "'new' cannot be used in a configuration");
        return;
    }
    if (!e->name) return;
    int s = sym(c, e->name);
    Class *cls = scr_vm_find_class(vm, s);
    if (!cls) {
        Suggest sg = {e->name, NULL, 0};
        for (int i = 0; i < vm->nclasses; i++) suggest(&sg, vm->classes[i]->name);
        char hint[128];
        hint_text(&sg, hint, sizeof hint);
        bool is_function = scr_vm_find_native(vm, s, -2) >= 0;
        for (int i = 0; i < vm->nfns; i++)
            if (!vm->fns[i]->cls && strcmp(vm->fns[i]->name, e->name) == 0) is_function = true;
        if (is_function)
            ERR(c, e, "'%s' is a function, not a type: call it without 'new'", e->name);
        else
            ERR(c, e, "undefined type '%s'%s", e->name, hint);
        return;
    }
    Method *ctor = scr_class_find_method(cls, cls->sym, e->n);
    Function *fn = ctor ? ctor->fn : NULL;
    if (!ctor) {
        bool has_ctor = scr_class_has_method_named(cls, cls->sym);
        if (has_ctor || e->n > 0) {
            char ml[128];
            bool any;
            arity_list(cls, cls->sym, ml, sizeof ml, &any);
            if (any) {
                ERR(c, e, "no constructor of %s takes %d argument%s (its constructors take %s)", cls->name, e->n, e->n == 1 ? "" : "s", ml);
            } else {
                /* Methods named with a capital that is not the type's own name
                 * look like constructors written for another name. */
                char look[160];
                size_t len = 0;
                look[0] = '\0';
                for (int i = 0; i < cls->nmethods; i++) {
                    const char *mn = vm->syms.names[cls->methods[i].sym];
                    if (mn[0] >= 'A' && mn[0] <= 'Z' && !strstr(look, mn) && len + strlen(mn) + 8 < sizeof look)
                        len += (size_t)snprintf(look + len, sizeof look - len, "%s'%s'", len ? ", " : "", mn);
                }
                if (len)
                    ERR(c, e, "no constructor of %s takes %d argument%s: %s has no constructor (its methods named %s look like constructors, but a constructor must be named like its type: 'method %s(...)')",
                        cls->name, e->n, e->n == 1 ? "" : "s", cls->name, look, cls->name);
                else
                    ERR(c, e, "no constructor of %s takes %d argument%s: %s has no constructor, so only 'new %s()' is allowed",
                        cls->name, e->n, e->n == 1 ? "" : "s", cls->name, cls->name);
            }
            return;
        }
        fn = cls->init;
    }
    arguments(c, e, base);
    set_line(c, e);
    emit_abc(c, OP_NEW, base, e->n, 0);
    int ci = 0, fi = 0;
    for (int i = 0; i < vm->nclasses; i++)
        if (vm->classes[i] == cls) ci = i;
    if (fn) fi = fn->index + 1;
    emit(c, (uint32_t)ci);
    emit(c, (uint32_t)fi);
}

/* The register to build a call in: dst itself when it is the top temporary. */
static int call_base(Comp *c, int dst, const Node *at)
{
    FnState *fs = c->fs;
    if (dst >= fs->localtop && dst == fs->nextreg - 1) return dst;
    return alloc_reg(c, at);
}

static bool config_section_key(Comp *c, Node *e, int dst)
{
    /* section.key: a key of another section, unless the name is a key here. */
    if (!c->config || e->a->kind != N_NAME) return false;
    int idx;
    if (resolve(c, e->a->name, &idx) != NAME_NONE) return false;
    int g = config_global(c, e->a->name, e->name);
    if (g >= 0) {
        emit_abx(c, OP_GETG, dst, g);
        return true;
    }
    size_t sl = strlen(e->a->name);
    bool section = false;
    Suggest sg = {e->name, NULL, 0};
    for (int i = 0; i < c->vm->nglobals; i++) {
        const char *n = c->vm->syms.names[c->vm->globals[i].sym];
        if (strncmp(n, e->a->name, sl) == 0 && n[sl] == '.') {
            section = true;
            suggest(&sg, n + sl + 1);
        }
    }
    char hint[128];
    hint_text(&sg, hint, sizeof hint);
    if (section)
        ERR(c, e, "no key '%s' defined above in section '%s'%s", e->name, e->a->name, hint);
    else
        ERR(c, e->a, "undefined name '%s' (neither a key of section '%s' nor a section defined above)", e->a->name, c->section);
    return true;
}

static void expr_to(Comp *c, Node *e, int dst)
{
    if (!e) return; /* the parser recovered here and reported it */
    FnState *fs = c->fs;
    int save = fs->nextreg;
    set_line(c, e);
    switch (e->kind) {
    case N_NUM: emit_abx(c, OP_LOADK, dst, const_real(c, e->num)); break;
    case N_STR: emit_abx(c, OP_LOADK, dst, const_string(c, e, e->str, e->slen)); break;
    case N_NULL: emit_abc(c, OP_LOADNULL, dst, 0, 0); break;
    case N_ERROR: emit_abc(c, OP_LOADNULL, dst, 0, 0); break;
    case N_THIS:
        if (!fs->cls || c->config) ERR(c, e, "'this' is only defined inside a method");
        else if (dst != 0) emit_abc(c, OP_MOVE, dst, 0, 0);
        break;
    case N_NAME: {
        int idx;
        switch (resolve(c, e->name, &idx)) {
        case NAME_LOCAL:
            if (idx != dst) emit_abc(c, OP_MOVE, dst, idx, 0);
            break;
        case NAME_MEMBER: emit_abc(c, OP_GETM, dst, idx, 0); break;
        case NAME_GLOBAL: emit_abx(c, OP_GETG, dst, idx); break;
        default:
            if (!c->config && scr_vm_find_class(c->vm, sym(c, e->name)))
                ERR(c, e, "'%s' is a type, not a value: create one with 'new %s(...)'", e->name, e->name);
            else
                undefined_name(c, e);
        }
        break;
    }
    case N_VEC:
        if (e->a->kind == N_NUM && e->b->kind == N_NUM && e->c->kind == N_NUM) {
            emit_abx(c, OP_LOADK, dst, add_const(c, auv_vector(e->a->num, e->b->num, e->c->num)));
        } else {
            int r = alloc_reg(c, e);
            alloc_reg(c, e);
            alloc_reg(c, e);
            expr_to(c, e->a, r);
            expr_to(c, e->b, r + 1);
            expr_to(c, e->c, r + 2);
            set_line(c, e);
            emit_abc(c, OP_NEWVEC, dst, r, 0);
        }
        break;
    case N_LIST: {
        int target = (e->n > 200 && dst < fs->localtop) ? alloc_reg(c, e) : dst;
        int inner = fs->nextreg;
        int done = 0;
        do {
            int chunk = e->n - done > 200 ? 200 : e->n - done;
            int base = fs->nextreg;
            for (int i = 0; i < chunk; i++) expr_to(c, e->items[done + i], alloc_reg(c, e->items[done + i]));
            set_line(c, e);
            emit_abc(c, done == 0 ? OP_NEWLIST : OP_APPEND, target, base, chunk);
            fs->nextreg = inner;
            done += chunk;
        } while (done < e->n);
        if (target != dst) emit_abc(c, OP_MOVE, dst, target, 0);
        break;
    }
    case N_UNARY: {
        int r = expr_any(c, e->a);
        set_line(c, e);
        emit_abc(c, e->op == TK_MINUS ? OP_NEG : OP_NOT, dst, r, 0);
        break;
    }
    case N_BINARY: binary_to(c, e->op, e->a, e->b, dst, e); break;
    case N_AND:
    case N_OR: {
        int t = dst < fs->localtop ? alloc_reg(c, e) : dst;
        JumpList f = {0};
        cond_jump(c, e, false, &f);
        emit_abx(c, OP_LOADK, t, const_real(c, 1));
        int j = emit_jump(c, OP_JMP, 0);
        patch_list(c, &f, fs->ncode, e);
        emit_abx(c, OP_LOADK, t, const_real(c, 0));
        patch_jump(c, j, fs->ncode, e);
        if (t != dst) emit_abc(c, OP_MOVE, dst, t, 0);
        break;
    }
    case N_CALL:
    case N_MCALL:
    case N_NEW: {
        int base = call_base(c, dst, e);
        if (e->kind == N_CALL) call_to(c, e, base);
        else if (e->kind == N_MCALL) mcall_to(c, e, base);
        else new_to(c, e, base);
        if (base != dst) emit_abc(c, OP_MOVE, dst, base, 0);
        break;
    }
    case N_MEMBER: {
        if (config_section_key(c, e, dst)) break;
        if (e->a->kind == N_THIS && fs->cls && !c->config) {
            int f = scr_class_find_field(fs->cls, sym(c, e->name));
            if (f >= 0) {
                emit_abc(c, OP_GETM, dst, f, 0);
                break;
            }
            Suggest sg = {e->name, NULL, 0};
            for (int i = 0; i < fs->cls->nfields; i++) suggest(&sg, c->vm->syms.names[fs->cls->field_syms[i]]);
            char hint[128];
            hint_text(&sg, hint, sizeof hint);
            ERR(c, e, "%s has no member '%s'%s", fs->cls->name, e->name, hint);
            break;
        }
        int r = expr_any(c, e->a);
        set_line(c, e);
        emit_abc(c, OP_GETF, dst, r, 0);
        emit(c, (uint32_t)add_cache(c, sym(c, e->name), 0, vector_component(e->name)));
        break;
    }
    case N_INDEX: {
        int ra = expr_any(c, e->a);
        int rb = expr_any(c, e->b);
        set_line(c, e);
        emit_abc(c, OP_GETI, dst, ra, rb);
        break;
    }
    default: ERR(c, e, "not an expression"); break;
    }
    fs->nextreg = save;
}

static bool is_comparison(TokKind op)
{
    return op == TK_LT || op == TK_LE || op == TK_GT || op == TK_GE || op == TK_EQ || op == TK_NE;
}

/* Jumps (to be patched) taken when e's truth equals `when`; falls through otherwise. */
static void cond_jump(Comp *c, Node *e, bool when, JumpList *out)
{
    if (!e) return;
    FnState *fs = c->fs;
    int save = fs->nextreg;
    set_line(c, e);
    if (e->kind == N_UNARY && e->op == TK_BANG) {
        cond_jump(c, e->a, !when, out);
        return;
    }
    if (e->kind == N_AND || e->kind == N_OR) {
        bool is_and = e->kind == N_AND;
        if (when != is_and) { /* and-false / or-true: either side decides */
            cond_jump(c, e->a, when, out);
            cond_jump(c, e->b, when, out);
        } else {
            JumpList skip = {0};
            cond_jump(c, e->a, !when, &skip);
            cond_jump(c, e->b, when, out);
            patch_list(c, &skip, fs->ncode, e);
        }
        return;
    }
    if (e->kind == N_NUM) {
        if ((e->num != 0) == when) jump_list_add(out, emit_jump(c, OP_JMP, 0));
        return;
    }
    if (e->kind == N_BINARY && is_comparison(e->op)) {
        int k;
        TokKind op = e->op;
        Node *a = e->a, *b = e->b;
        if (a->kind == N_NUM && b->kind != N_NUM) { /* constant on the left: swap */
            Node *t = a;
            a = b;
            b = t;
            op = op == TK_LT ? TK_GT : op == TK_GT ? TK_LT : op == TK_LE ? TK_GE : op == TK_GE ? TK_LE : op;
        }
        if (b->kind == N_NUM && small_const(c, b, &k)) {
            int ra = expr_any(c, a);
            int opc = op == TK_LT ? OP_JLTK : op == TK_LE ? OP_JLEK : op == TK_GT ? OP_JGTK : op == TK_GE ? OP_JGEK : op == TK_EQ ? OP_JEQK : OP_JNEK;
            set_line(c, e);
            jump_list_add(out, emit_abc(c, opc, ra, k, when));
            emit(c, 0);
        } else {
            int ra = expr_any(c, a);
            int rb = expr_any(c, b);
            set_line(c, e);
            int at;
            switch (op) {
            case TK_LT: at = emit_abc(c, OP_JLT, ra, rb, when); break;
            case TK_LE: at = emit_abc(c, OP_JLE, ra, rb, when); break;
            case TK_GT: at = emit_abc(c, OP_JLT, rb, ra, when); break;
            case TK_GE: at = emit_abc(c, OP_JLE, rb, ra, when); break;
            case TK_EQ: at = emit_abc(c, OP_JEQ, ra, rb, when); break;
            default: at = emit_abc(c, OP_JNE, ra, rb, when); break;
            }
            emit(c, 0);
            jump_list_add(out, at);
        }
        fs->nextreg = save;
        return;
    }
    int r = expr_any(c, e);
    set_line(c, e);
    jump_list_add(out, emit_jump(c, when ? OP_JT : OP_JF, r));
    fs->nextreg = save;
}

/* ------------------------------------------------------------ statements */

static void statement(Comp *c, Node *s);

/* Stores register r into the place an lvalue names. */
static void store_reg(Comp *c, Node *lv, int r)
{
    FnState *fs = c->fs;
    int save = fs->nextreg;
    set_line(c, lv);
    if (lv->kind == N_NAME) {
        int idx;
        switch (resolve(c, lv->name, &idx)) {
        case NAME_LOCAL:
            if (idx != r) emit_abc(c, OP_MOVE, idx, r, 0);
            break;
        case NAME_MEMBER: emit_abc(c, OP_SETM, idx, r, 0); break;
        case NAME_GLOBAL:
            if (c->vm->globals[idx].is_const) ERR(c, lv, "'%s' is a constant and cannot be assigned to", lv->name);
            else emit_abx(c, OP_SETG, r, idx);
            break;
        default: undefined_name(c, lv); break;
        }
    } else if (lv->kind == N_MEMBER) {
        if (lv->a->kind == N_THIS && fs->cls) {
            int f = scr_class_find_field(fs->cls, sym(c, lv->name));
            if (f < 0) ERR(c, lv, "%s has no member '%s'", fs->cls->name, lv->name);
            else emit_abc(c, OP_SETM, f, r, 0);
        } else {
            int ro = expr_any(c, lv->a);
            set_line(c, lv);
            emit_abc(c, OP_SETF, ro, r, 0);
            emit(c, (uint32_t)add_cache(c, sym(c, lv->name), 0, vector_component(lv->name)));
            /* Vectors are values: write the changed copy back where it came from. */
            Node *o = lv->a;
            bool local = o->kind == N_NAME && find_local(fs, o->name) >= 0;
            if (!local && (o->kind == N_NAME || o->kind == N_MEMBER || o->kind == N_INDEX)) store_reg(c, o, ro);
        }
    } else if (lv->kind == N_INDEX) {
        int ra = expr_any(c, lv->a);
        int ri = expr_any(c, lv->b);
        set_line(c, lv);
        emit_abc(c, OP_SETI, ra, ri, r);
    }
    fs->nextreg = save;
}

static Node *synth_binary(Comp *c, TokKind op, Node *a, Node *b, const Node *at)
{
    Node *n = scr_arena_alloc(c->arena, sizeof *n);
    if (!n) return b;
    n->kind = N_BINARY;
    n->line = at->line;
    n->col = at->col;
    n->op = op == TK_PLUSEQ ? TK_PLUS : op == TK_MINUSEQ ? TK_MINUS : op == TK_STAREQ ? TK_STAR : TK_SLASH;
    n->a = a;
    n->b = b;
    return n;
}

/* Does evaluating e call anything (which could change a member under us)? */
static bool has_call(const Node *e)
{
    if (!e) return false;
    if (e->kind == N_CALL || e->kind == N_MCALL || e->kind == N_NEW) return true;
    if (has_call(e->a) || has_call(e->b) || has_call(e->c)) return true;
    for (int i = 0; i < e->n; i++)
        if (has_call(e->items[i])) return true;
    return false;
}

static void assignment(Comp *c, Node *s)
{
    FnState *fs = c->fs;
    Node *lv = s->a;
    if (!lv || !s->b) return;
    Node *value = s->op == TK_ASSIGN ? s->b : synth_binary(c, s->op, lv, s->b, s);
    if (lv->kind == N_NAME) {
        int idx;
        NameKind k = resolve(c, lv->name, &idx);
        if (k == NAME_LOCAL) {
            expr_to(c, value, idx);
            return;
        }
        if (k == NAME_NONE) {
            if (s->op != TK_ASSIGN) {
                undefined_name(c, lv);
                return;
            }
            if (scr_vm_find_class(c->vm, sym(c, lv->name))) {
                ERR(c, lv, "'%s' is a type and cannot be assigned to", lv->name);
                return;
            }
            int r = new_local_reg(c, lv);
            expr_to(c, value, r);
            declare_local(c, lv->name, r, lv);
            return;
        }
    }
    if (lv->kind != N_NAME && lv->kind != N_MEMBER && lv->kind != N_INDEX) return; /* reported by the parser */
    int member;
    if (lv->kind == N_NAME && value->kind == N_BINARY && value->op == TK_PLUS && value->a->kind == N_NAME && !has_call(value->b) &&
        strcmp(value->a->name, lv->name) == 0 && resolve(c, lv->name, &member) == NAME_MEMBER) {
        /* pos = pos + e, pos += e: one instruction for the member */
        int r = alloc_reg(c, s);
        expr_to(c, value->b, r);
        set_line(c, s);
        emit_abc(c, OP_INCM, member, r, 0);
        fs->nextreg = r;
        return;
    }
    int r = alloc_reg(c, s);
    expr_to(c, value, r);
    store_reg(c, lv, r);
    fs->nextreg = r;
}

static Value type_default(TokKind type)
{
    switch (type) {
    case TK_REAL: return auv_real(0);
    case TK_VECTOR: return auv_vector(0, 0, 0);
    default: return auv_null(); /* strings and lists are made by code */
    }
}

/* Code that sets register/target to the default of a declared type. */
static void default_to(Comp *c, TokKind type, int dst, const Node *at)
{
    switch (type) {
    case TK_REAL: emit_abx(c, OP_LOADK, dst, const_real(c, 0)); break;
    case TK_VECTOR: emit_abx(c, OP_LOADK, dst, add_const(c, auv_vector(0, 0, 0))); break;
    case TK_STRINGT: emit_abx(c, OP_LOADK, dst, const_string(c, at, "", 0)); break;
    case TK_LIST: emit_abc(c, OP_NEWLIST, dst, 0, 0); break;
    default: emit_abc(c, OP_LOADNULL, dst, 0, 0); break;
    }
}

static void var_decl(Comp *c, Node *s)
{
    if (!s->name) return;
    FnState *fs = c->fs;
    int r = find_local(fs, s->name);
    if (r < 0) r = new_local_reg(c, s);
    if (s->a) expr_to(c, s->a, r);
    else default_to(c, s->op, r, s);
    if (find_local(fs, s->name) < 0) declare_local(c, s->name, r, s);
}

static void loop_body(Comp *c, Loop *loop, Node *body)
{
    FnState *fs = c->fs;
    loop->outer = fs->loop;
    fs->loop = loop;
    statement(c, body);
    fs->loop = loop->outer;
}

/* `i += k` then `if (i <= n) goto top` at a loop's bottom become one LOOPK. */
static void fuse_loop_step(Comp *c, int cont, int bottom)
{
    FnState *fs = c->fs;
    if (bottom != cont + 1 || fs->ncode != bottom + 2) return;
    uint32_t step = fs->code[cont], test = fs->code[bottom];
    int top = INS_OP(test);
    if (INS_OP(step) != OP_ADDK || INS_A(step) != INS_B(step) || INS_A(test) != INS_A(step) || INS_C(test) != 1) return;
    int kind = top == OP_JLTK ? 0 : top == OP_JLEK ? 1 : top == OP_JGTK ? 2 : top == OP_JGEK ? 3 : -1;
    if (kind < 0) return;
    int target = bottom + 2 + (int32_t)fs->code[bottom + 1];
    int32_t off = target - (cont + 2);
    fs->code[cont] = INS_ABC(OP_LOOPK, INS_A(step), INS_C(step), INS_B(test));
    fs->code[cont + 1] = ((uint32_t)off << 2) | (uint32_t)kind;
    fs->lines[cont + 1] = fs->lines[cont];
    fs->ncode = cont + 2;
}

static void statement(Comp *c, Node *s)
{
    if (!s) return;
    FnState *fs = c->fs;
    set_line(c, s);
    fs->nextreg = fs->localtop;
    switch (s->kind) {
    case N_EXPR: {
        Node *e = s->a;
        if (e->kind == N_ERROR) break;
        if (e->kind == N_NAME && find_local(fs, e->name) >= 0) break;
        int r = alloc_reg(c, e);
        expr_to(c, e, r);
        break;
    }
    case N_ASSIGN: assignment(c, s); break;
    case N_VARDECL: var_decl(c, s); break;
    case N_BLOCK:
        for (int i = 0; i < s->n; i++) statement(c, s->items[i]);
        break;
    case N_IF: {
        JumpList f = {0};
        cond_jump(c, s->a, false, &f);
        statement(c, s->b);
        if (s->c) {
            int j = emit_jump(c, OP_JMP, 0);
            patch_list(c, &f, fs->ncode, s);
            statement(c, s->c);
            patch_jump(c, j, fs->ncode, s);
        } else {
            patch_list(c, &f, fs->ncode, s);
        }
        break;
    }
    case N_WHILE:
    case N_FOR: {
        bool is_for = s->kind == N_FOR;
        if (is_for && s->a) statement(c, s->a);
        Node *cond = is_for ? s->b : s->a;
        Node *body = is_for ? s->d : s->b;
        /* Tested once on entry, then at the bottom: one jump per iteration. */
        JumpList exit = {0};
        cond_jump(c, cond, false, &exit);
        fs->nextreg = fs->localtop;
        int top = fs->ncode;
        Loop loop;
        memset(&loop, 0, sizeof loop);
        loop_body(c, &loop, body);
        int cont = fs->ncode;
        patch_list(c, &loop.conts, cont, s);
        if (is_for && s->c) statement(c, s->c);
        fs->nextreg = fs->localtop;
        set_line(c, s);
        if (cond) {
            int bottom = fs->ncode;
            JumpList back = {0};
            cond_jump(c, cond, true, &back);
            patch_list(c, &back, top, s);
            fuse_loop_step(c, cont, bottom);
        } else {
            patch_jump(c, emit_jump(c, OP_JMP, 0), top, s);
        }
        patch_list(c, &exit, fs->ncode, s);
        patch_list(c, &loop.breaks, fs->ncode, s);
        break;
    }
    case N_BREAK:
    case N_CONTINUE:
        if (!fs->loop) {
            ERR(c, s, "'%s' outside a loop", s->kind == N_BREAK ? "break" : "continue");
            break;
        }
        jump_list_add(s->kind == N_BREAK ? &fs->loop->breaks : &fs->loop->conts, emit_jump(c, OP_JMP, 0));
        break;
    case N_RETURN:
        if (s->a) {
            if (fs->is_ctor) {
                ERR(c, s, "a constructor cannot return a value (it gives the new object)");
                break;
            }
            int r = expr_any(c, s->a);
            set_line(c, s);
            emit_abc(c, OP_RET, r, 0, 0);
        } else {
            emit_abc(c, OP_RET0, 0, 0, 0);
        }
        break;
    default: break;
    }
    fs->nextreg = fs->localtop;
}

/* ------------------------------------------------------------ functions and classes */

static void fs_begin(Comp *c, FnState *fs, Function *fn, Class *cls)
{
    memset(fs, 0, sizeof *fs);
    fs->fn = fn;
    fs->cls = cls;
    fs->is_ctor = fn->is_ctor;
    fs->localtop = fs->nextreg = 1 + fn->arity;
    fs->maxreg = fs->localtop;
    fs->line = fn->line;
    c->fs = fs;
}

static void fs_end(Comp *c, FnState *fs)
{
    emit_abc(c, OP_RET0, 0, 0, 0);
    Function *fn = fs->fn;
    if (fs->too_many_consts)
        scr_diag_add(c->diags, fn->line, 1, "%s has too many constants (more than 65535): split it, or build the data in a loop", fn->name);
    free(fn->code);
    free(fn->lines);
    free(fn->consts);
    free(fn->caches);
    fn->code = fs->code;
    fn->lines = fs->lines;
    fn->ncode = fs->ncode;
    fn->consts = fs->consts;
    fn->nconsts = fs->nconsts;
    fn->caches = fs->caches;
    fn->ncaches = fs->ncaches;
    fn->nregs = fs->maxreg + 1;
    fn->nlocals = fs->localtop;
    c->fs = NULL;
}

static Function *new_function(auv_vm *vm, const char *cls, const char *name, int arity, const char *file, int line)
{
    Function *fn = calloc(1, sizeof *fn);
    if (!fn) return NULL;
    size_t n = strlen(name) + (cls ? strlen(cls) + 1 : 0) + 1;
    fn->name = malloc(n);
    if (!fn->name) {
        free(fn);
        return NULL;
    }
    if (cls) snprintf(fn->name, n, "%s.%s", cls, name);
    else snprintf(fn->name, n, "%s", name);
    fn->arity = arity;
    fn->file = file;
    fn->line = line;
    if (scr_vm_add_function(vm, fn) < 0) {
        scr_function_free(fn);
        return NULL;
    }
    return fn;
}

/* Member initializers, run at the start of every constructor. */
static void member_inits(Comp *c, Node *decl)
{
    Class *cls = c->fs->cls;
    for (int i = 0; i < decl->n; i++) {
        Node *m = decl->items[i];
        if (m->kind != N_MEMBERDECL || !m->name) continue;
        int f = scr_class_find_field(cls, sym(c, m->name));
        if (f < 0) continue;
        c->fs->nextreg = c->fs->localtop;
        if (m->a) {
            int r = alloc_reg(c, m);
            expr_to(c, m->a, r);
            emit_abc(c, OP_SETM, f, r, 0);
        } else if (m->op == TK_LIST) {
            int r = alloc_reg(c, m);
            set_line(c, m);
            emit_abc(c, OP_NEWLIST, r, 0, 0);
            emit_abc(c, OP_SETM, f, r, 0);
        }
    }
    c->fs->nextreg = c->fs->localtop;
}

static bool class_needs_init(Node *decl)
{
    for (int i = 0; i < decl->n; i++) {
        Node *m = decl->items[i];
        if (m->kind == N_MEMBERDECL && (m->a || m->op == TK_LIST)) return true;
    }
    return false;
}

static void compile_body(Comp *c, Function *fn, Class *cls, Node *decl, Node *cls_decl)
{
    FnState fs;
    fs_begin(c, &fs, fn, cls);
    for (int i = 0; decl && i < decl->n; i++) declare_local(c, decl->items[i]->name, 1 + i, decl->items[i]);
    if (fn->is_ctor) member_inits(c, cls_decl);
    if (decl && decl->a) statement(c, decl->a);
    fs_end(c, &fs);
}

static Class *declare_class(Comp *c, Node *d)
{
    auv_vm *vm = c->vm;
    int s = sym(c, d->name);
    Class *old = scr_vm_find_class(vm, s);
    if (old) {
        ERR(c, d, "type '%s' is already defined at %s:%d", d->name, old->file, old->line);
        return NULL;
    }
    Class *cls = calloc(1, sizeof *cls);
    if (!cls) return NULL;
    cls->name = strdup(d->name);
    cls->sym = s;
    cls->is_behavior = d->flag;
    cls->file = c->file;
    cls->line = d->line;
    int nf = 0, nm = 0;
    for (int i = 0; i < d->n; i++) {
        if (d->items[i]->kind == N_MEMBERDECL) nf++;
        else nm++;
    }
    cls->field_syms = calloc((size_t)nf + 1, sizeof(int));
    cls->field_defaults = calloc((size_t)nf + 1, sizeof(Value));
    cls->field_is_list = calloc((size_t)nf + 1, sizeof(bool));
    cls->methods = calloc((size_t)nm + 1, sizeof(Method));
    if (!cls->name || !cls->field_syms || !cls->field_defaults || !cls->field_is_list || !cls->methods) {
        scr_class_free(cls);
        return NULL;
    }
    if (vm->nclasses == vm->capclasses) {
        int cap = vm->capclasses ? vm->capclasses * 2 : 16;
        Class **v = realloc(vm->classes, (size_t)cap * sizeof *v);
        if (!v) {
            scr_class_free(cls);
            return NULL;
        }
        vm->classes = v;
        vm->capclasses = cap;
    }
    vm->classes[vm->nclasses++] = cls;
    for (int i = 0; i < d->n; i++) {
        Node *m = d->items[i];
        if (!m->name) continue;
        int ms = sym(c, m->name);
        if (m->kind == N_MEMBERDECL) {
            if (scr_class_find_field(cls, ms) >= 0) {
                ERR(c, m, "member '%s' is declared twice in %s", m->name, cls->name);
                continue;
            }
            cls->field_syms[cls->nfields] = ms;
            cls->field_is_list[cls->nfields] = m->op == TK_LIST;
            if (m->op == TK_STRINGT && !m->a) {
                ObjString *e = scr_vm_new_string(vm, "", 0);
                cls->field_defaults[cls->nfields] = e ? val_obj(AUV_STRING, e) : auv_null();
            } else {
                cls->field_defaults[cls->nfields] = type_default(m->op);
            }
            cls->nfields++;
        } else {
            if (scr_class_find_method(cls, ms, m->n)) {
                ERR(c, m, "method '%s' with %d parameter%s is defined twice in %s", m->name, m->n, m->n == 1 ? "" : "s", cls->name);
                continue;
            }
            Function *fn = new_function(vm, cls->name, m->name, m->n, c->file, m->line);
            if (!fn) continue;
            fn->cls = cls;
            fn->is_ctor = ms == s;
            cls->methods[cls->nmethods].sym = ms;
            cls->methods[cls->nmethods].arity = m->n;
            cls->methods[cls->nmethods].fn = fn;
            cls->nmethods++;
        }
    }
    if (!scr_class_has_method_named(cls, s) && class_needs_init(d)) {
        cls->init = new_function(vm, cls->name, cls->name, 0, c->file, d->line);
        if (cls->init) {
            cls->init->cls = cls;
            cls->init->is_ctor = true;
        }
    }
    return cls;
}

static void compile_class(Comp *c, Node *d, Class *cls)
{
    for (int i = 0; i < d->n; i++) {
        Node *m = d->items[i];
        if (m->kind != N_FUNC) continue;
        Method *meth = scr_class_find_method(cls, sym(c, m->name), m->n);
        if (meth && meth->fn->code == NULL) compile_body(c, meth->fn, cls, m, d);
    }
    if (cls->init) compile_body(c, cls->init, cls, NULL, d);
}

int scr_compile_source(auv_vm *vm, const char *file, const char *src, Function **load_fn)
{
    Arena arena = {0};
    Diags diags = {0};
    Node *root = scr_parse_script(src, &arena, &diags);
    Comp c;
    memset(&c, 0, sizeof c);
    c.vm = vm;
    c.file = file;
    c.diags = &diags;
    c.arena = &arena;
    int nfns = vm->nfns, nclasses = vm->nclasses, nglobals = vm->nglobals;
    bool gc = vm->gc_off;
    vm->gc_off = true; /* constants are not rooted until the functions are done */
    Class **classes = root ? calloc((size_t)root->n + 1, sizeof *classes) : NULL;
    Function **funcs = root ? calloc((size_t)root->n + 1, sizeof *funcs) : NULL;
    Function *load = new_function(vm, NULL, "(load)", 0, file, 1);
    if (!root || !classes || !funcs || !load) {
        scr_diag_add(&diags, 1, 1, "out of memory while compiling");
    } else {
        /* Pass 1: declarations. */
        for (int i = 0; i < root->n; i++) {
            Node *d = root->items[i];
            if (d->kind == N_CLASS && d->name) {
                classes[i] = declare_class(&c, d);
            } else if (d->kind == N_FUNC) {
                int s = sym(&c, d->name);
                Function *old = scr_vm_find_function(vm, s, d->n);
                if (old)
                    ERR(&c, d, "function '%s' with %d parameter%s is already defined at %s:%d", d->name, d->n, d->n == 1 ? "" : "s",
                        old->file, old->line);
                else
                    funcs[i] = new_function(vm, NULL, d->name, d->n, file, d->line);
            } else if (d->kind == N_GLOBAL && d->name) {
                int s = sym(&c, d->name);
                int g = scr_vm_find_global(vm, s);
                if (g >= 0 && vm->globals[g].is_const) ERR(&c, d, "'%s' is a built-in constant and cannot be redefined", d->name);
                else if (g >= 0) ERR(&c, d, "global '%s' is already defined at %s:%d", d->name, vm->globals[g].file, vm->globals[g].line);
                else if ((g = scr_vm_add_global(vm, s, file, d->line)) >= 0) vm->globals[g].v = type_default(d->op);
            }
        }
        /* Pass 2: bodies. Global initializers run in declaration order. */
        FnState fs;
        fs_begin(&c, &fs, load, NULL);
        for (int i = 0; i < root->n; i++) {
            Node *d = root->items[i];
            if (d->kind != N_GLOBAL || !d->name) continue;
            int g = scr_vm_find_global(vm, sym(&c, d->name));
            if (g < nglobals) continue;
            fs.nextreg = fs.localtop;
            int r = alloc_reg(&c, d);
            if (d->a) expr_to(&c, d->a, r);
            else if (d->op == TK_STRINGT || d->op == TK_LIST) default_to(&c, d->op, r, d);
            else continue;
            set_line(&c, d);
            emit_abx(&c, OP_SETG, r, g);
        }
        fs_end(&c, &fs);
        for (int i = 0; i < root->n; i++) {
            Node *d = root->items[i];
            if (d->kind == N_FUNC && funcs[i]) compile_body(&c, funcs[i], NULL, d, NULL);
            else if (d->kind == N_CLASS && classes[i]) compile_class(&c, d, classes[i]);
        }
    }
    free(classes);
    free(funcs);
    vm->gc_off = gc;
    int rc = AUV_OK;
    if (diags.n) {
        scr_diags_sort(&diags);
        scr_vm_error_reset(vm);
        for (int i = 0; i < diags.n; i++) scr_vm_error_add(vm, "%s:%d:%d: error: %s\n", file, diags.v[i].line, diags.v[i].col, diags.v[i].msg);
        /* Undo what this file declared. */
        while (vm->nfns > nfns) scr_function_free(vm->fns[--vm->nfns]);
        while (vm->nclasses > nclasses) scr_class_free(vm->classes[--vm->nclasses]);
        vm->nglobals = nglobals;
        load = NULL;
        rc = AUV_ERR_COMPILE;
    }
    *load_fn = load;
    scr_diags_free(&diags);
    scr_arena_free(&arena);
    return rc;
}

/* ------------------------------------------------------------ configurations */

int scr_compile_config_expr(auv_vm *vm, const char *file, const Node *section, Node *expr, Diags *diags, Arena *arena,
                        Function **out)
{
    Comp c;
    memset(&c, 0, sizeof c);
    c.vm = vm;
    c.file = file;
    c.diags = diags;
    c.config = true;
    c.section = section->name;
    c.section_node = section;
    c.arena = arena;
    int before = diags->n;
    bool gc = vm->gc_off;
    vm->gc_off = true;
    Function *fn = new_function(vm, NULL, "(configuration)", 0, file, expr->line);
    *out = NULL;
    if (!fn) {
        vm->gc_off = gc;
        scr_diag_add(diags, expr->line, expr->col, "out of memory");
        return AUV_ERR_COMPILE;
    }
    FnState fs;
    fs_begin(&c, &fs, fn, NULL);
    int r = alloc_reg(&c, expr);
    expr_to(&c, expr, r);
    emit_abc(&c, OP_RET, r, 0, 0);
    fs_end(&c, &fs);
    vm->gc_off = gc;
    if (diags->n > before) {
        vm->nfns--;
        scr_function_free(fn);
        return AUV_ERR_COMPILE;
    }
    *out = fn;
    return AUV_OK;
}
