/* The parser: tokens to a syntax tree, by recursive descent. On an error it
 * records a diagnostic, skips to the next statement or declaration and goes
 * on, so one run reports every syntax error of a file. */
#include "script/ast.h"

#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* ------------------------------------------------------------ diagnostics and arena */

void scr_diag_add(Diags *d, int line, int col, const char *fmt, ...)
{
    char buf[512];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    for (int i = 0; i < d->n; i++) /* one message per place is enough */
        if (d->v[i].line == line && d->v[i].col == col) return;
    if (d->n == d->cap) {
        int cap = d->cap ? d->cap * 2 : 16;
        Diag *v = realloc(d->v, (size_t)cap * sizeof *v);
        if (!v) return;
        d->v = v;
        d->cap = cap;
    }
    d->v[d->n].line = line;
    d->v[d->n].col = col;
    d->v[d->n].msg = strdup(buf);
    if (d->v[d->n].msg) d->n++;
}

static int diag_cmp(const void *a, const void *b)
{
    const Diag *x = a, *y = b;
    if (x->line != y->line) return x->line < y->line ? -1 : 1;
    return x->col < y->col ? -1 : x->col > y->col;
}

void scr_diags_sort(Diags *d)
{
    if (d->n > 1) qsort(d->v, (size_t)d->n, sizeof d->v[0], diag_cmp);
}

void scr_diags_free(Diags *d)
{
    for (int i = 0; i < d->n; i++) free(d->v[i].msg);
    free(d->v);
    d->v = NULL;
    d->n = d->cap = 0;
}

struct ArenaBlock {
    struct ArenaBlock *next;
    size_t used, cap;
    _Alignas(16) unsigned char data[];
};

void *scr_arena_alloc(Arena *a, size_t n)
{
    n = (n + 15) & ~(size_t)15;
    struct ArenaBlock *b = a->blocks;
    if (!b || b->used + n > b->cap) {
        size_t cap = n > 65536 ? n : 65536;
        b = malloc(sizeof *b + cap);
        if (!b) return NULL;
        b->next = a->blocks;
        b->used = 0;
        b->cap = cap;
        a->blocks = b;
    }
    void *p = b->data + b->used;
    b->used += n;
    memset(p, 0, n);
    return p;
}

void scr_arena_free(Arena *a)
{
    while (a->blocks) {
        struct ArenaBlock *n = a->blocks->next;
        free(a->blocks);
        a->blocks = n;
    }
}

/* ------------------------------------------------------------ parser state */

typedef struct Parser {
    Token *toks;
    int ntoks, pos;
    Arena *arena;
    Diags *diags;
    bool panic; /* an error was reported and not yet recovered from */
    bool oom;
    int depth; /* nesting of expressions and statements, bounded so the C stack is */
} Parser;

#define MAX_NESTING 200

static Token *peek(Parser *p) { return &p->toks[p->pos]; }
static Token *peek2(Parser *p) { return &p->toks[p->pos + 1 < p->ntoks ? p->pos + 1 : p->pos]; }
static Token *advance(Parser *p)
{
    Token *t = &p->toks[p->pos];
    if (t->kind != TK_EOF) p->pos++;
    return t;
}
static bool check(Parser *p, TokKind k) { return peek(p)->kind == k; }
static bool match(Parser *p, TokKind k)
{
    if (!check(p, k)) return false;
    advance(p);
    return true;
}

static void describe(const Token *t, char *out, size_t n)
{
    if (t->kind == TK_IDENT) snprintf(out, n, "name '%.*s'", t->len > 40 ? 40 : t->len, t->start);
    else if (t->kind == TK_NUMBER || t->kind == TK_STRING) snprintf(out, n, "%s %.*s", scr_token_kind_text(t->kind), t->len > 40 ? 40 : t->len, t->start);
    else snprintf(out, n, "%s", scr_token_kind_text(t->kind));
}

static void error_at(Parser *p, const Token *t, const char *fmt, ...) __attribute__((format(printf, 3, 4)));
static void error_at(Parser *p, const Token *t, const char *fmt, ...)
{
    if (p->panic) return;
    p->panic = true;
    if (t->kind == TK_ERROR) return; /* the lexer reported it */
    char msg[400];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    scr_diag_add(p->diags, t->line, t->col, "%s", msg);
}

static bool expect(Parser *p, TokKind k, const char *where)
{
    if (match(p, k)) return true;
    char found[64];
    describe(peek(p), found, sizeof found);
    error_at(p, peek(p), "expected %s %s, found %s", scr_token_kind_text(k), where, found);
    return false;
}

static Node *node(Parser *p, NodeKind k, const Token *t)
{
    Node *n = scr_arena_alloc(p->arena, sizeof *n);
    if (!n) {
        p->oom = true;
        static Node dummy;
        memset(&dummy, 0, sizeof dummy);
        dummy.kind = N_ERROR;
        return &dummy;
    }
    n->kind = k;
    n->line = t->line;
    n->col = t->col;
    return n;
}

static char *copy_name(Parser *p, const Token *t)
{
    char *s = scr_arena_alloc(p->arena, (size_t)t->len + 1);
    if (!s) {
        p->oom = true;
        return (char *)"";
    }
    memcpy(s, t->start, (size_t)t->len);
    s[t->len] = '\0';
    return s;
}

/* A growing list of nodes, copied into the arena when done. */
typedef struct NodeVec {
    Node **v;
    int n, cap;
} NodeVec;

static void nv_push(NodeVec *v, Node *x)
{
    if (!x) return;
    if (v->n == v->cap) {
        int cap = v->cap ? v->cap * 2 : 8;
        Node **nv = realloc(v->v, (size_t)cap * sizeof *nv);
        if (!nv) return;
        v->v = nv;
        v->cap = cap;
    }
    v->v[v->n++] = x;
}

static void nv_finish(Parser *p, NodeVec *v, Node *into)
{
    into->n = v->n;
    into->items = v->n ? scr_arena_alloc(p->arena, (size_t)v->n * sizeof(Node *)) : NULL;
    if (v->n && !into->items) {
        p->oom = true;
        into->n = 0;
    } else if (v->n) {
        memcpy(into->items, v->v, (size_t)v->n * sizeof(Node *));
    }
    free(v->v);
    v->v = NULL;
    v->n = v->cap = 0;
}

/* ------------------------------------------------------------ expressions */

static Node *expression(Parser *p);

static void arguments(Parser *p, Node *call, TokKind close, const char *what)
{
    NodeVec args = {0};
    if (!check(p, close)) {
        do {
            if (check(p, close)) break; /* a trailing comma is allowed */
            nv_push(&args, expression(p));
            if (p->panic) break;
        } while (match(p, TK_COMMA));
    }
    if (!p->panic) expect(p, close, what);
    nv_finish(p, &args, call);
}

static bool is_type_keyword(TokKind k)
{
    return k == TK_REAL || k == TK_STRINGT || k == TK_VECTOR || k == TK_LIST || k == TK_VAR;
}

static Node *primary(Parser *p)
{
    Token *t = peek(p);
    Node *n;
    switch (t->kind) {
    case TK_NUMBER:
        advance(p);
        n = node(p, N_NUM, t);
        n->num = t->num;
        return n;
    case TK_STRING: {
        advance(p);
        n = node(p, N_STR, t);
        n->str = scr_arena_alloc(p->arena, (size_t)t->len + 1);
        if (!n->str) {
            p->oom = true;
            return n;
        }
        n->slen = scr_token_string_value(t, n->str);
        return n;
    }
    case TK_TRUE:
    case TK_FALSE:
        advance(p);
        n = node(p, N_NUM, t);
        n->num = t->kind == TK_TRUE;
        return n;
    case TK_NUL: advance(p); return node(p, N_NULL, t);
    case TK_THIS: advance(p); return node(p, N_THIS, t);
    case TK_IDENT:
        advance(p);
        if (check(p, TK_LPAREN)) {
            advance(p);
            n = node(p, N_CALL, t);
            n->name = copy_name(p, t);
            arguments(p, n, TK_RPAREN, "after the arguments");
            return n;
        }
        n = node(p, N_NAME, t);
        n->name = copy_name(p, t);
        return n;
    case TK_LPAREN:
        advance(p);
        n = expression(p);
        if (!p->panic) expect(p, TK_RPAREN, "to close '('");
        return n;
    case TK_LBRACKET: {
        advance(p);
        Node *tmp = node(p, N_VEC, t);
        arguments(p, tmp, TK_RBRACKET, "after the vector's components");
        if (!p->panic && tmp->n != 3) {
            scr_diag_add(p->diags, t->line, t->col, "a vector has 3 components [x, y, z], this one has %d", tmp->n);
        }
        if (tmp->n == 3) {
            tmp->a = tmp->items[0];
            tmp->b = tmp->items[1];
            tmp->c = tmp->items[2];
        } else {
            tmp->kind = N_ERROR;
        }
        return tmp;
    }
    case TK_LBRACE:
        advance(p);
        n = node(p, N_LIST, t);
        arguments(p, n, TK_RBRACE, "after the list's items");
        return n;
    case TK_NEW: {
        advance(p);
        Token *name = peek(p);
        n = node(p, N_NEW, t);
        if (!expect(p, TK_IDENT, "after 'new' (the name of a class or behavior)")) return n;
        n->name = copy_name(p, name);
        if (!expect(p, TK_LPAREN, "after the type's name in 'new'")) return n;
        arguments(p, n, TK_RPAREN, "after the arguments");
        return n;
    }
    default: {
        char found[64];
        describe(t, found, sizeof found);
        if (is_type_keyword(t->kind))
            error_at(p, t, "unexpected %s: a declaration like '%s x = ...;' is a statement of its own", found, scr_token_kind_text(t->kind));
        else
            error_at(p, t, "expected an expression, found %s", found);
        n = node(p, N_ERROR, t);
        return n;
    }
    }
}

static Node *postfix(Parser *p)
{
    Node *e = primary(p);
    while (!p->panic) {
        Token *t = peek(p);
        if (t->kind == TK_DOT) {
            advance(p);
            Token *name = peek(p);
            if (!scr_token_is_word(name->kind)) {
                expect(p, TK_IDENT, "after '.' (a member or method name)");
                return e;
            }
            advance(p);
            Node *m;
            if (check(p, TK_LPAREN)) {
                advance(p);
                m = node(p, N_MCALL, name);
                m->a = e;
                m->name = copy_name(p, name);
                arguments(p, m, TK_RPAREN, "after the arguments");
            } else {
                m = node(p, N_MEMBER, name);
                m->a = e;
                m->name = copy_name(p, name);
            }
            e = m;
        } else if (t->kind == TK_LBRACKET) {
            advance(p);
            Node *ix = node(p, N_INDEX, t);
            ix->a = e;
            ix->b = expression(p);
            if (!p->panic) expect(p, TK_RBRACKET, "after the index");
            e = ix;
        } else if (t->kind == TK_LPAREN && e->kind != N_NAME) {
            error_at(p, t, "only a function or a method can be called");
            return e;
        } else {
            return e;
        }
    }
    return e;
}

static bool too_deep(Parser *p)
{
    if (p->depth < MAX_NESTING) return false;
    error_at(p, peek(p), "nested too deeply (more than %d levels): split the expression or the statement", MAX_NESTING);
    return true;
}

static Node *unary(Parser *p)
{
    Token *t = peek(p);
    if (too_deep(p)) return node(p, N_ERROR, t);
    if (t->kind == TK_MINUS || t->kind == TK_BANG) {
        advance(p);
        p->depth++;
        Node *operand = unary(p);
        p->depth--;
        if (t->kind == TK_MINUS && operand->kind == N_NUM) { /* a negative literal */
            operand->num = -operand->num;
            operand->line = t->line;
            operand->col = t->col;
            return operand;
        }
        Node *n = node(p, N_UNARY, t);
        n->op = t->kind;
        n->a = operand;
        return n;
    }
    return postfix(p);
}

typedef Node *(*ParseFn)(Parser *);

static Node *binary_level(Parser *p, ParseFn next, const TokKind *ops, NodeKind kind)
{
    Node *l = next(p);
    int chain = 0; /* a chain a+b+c+... nests to the left: the compiler recurses on it */
    for (;;) {
        Token *t = peek(p);
        bool hit = false;
        for (const TokKind *o = ops; *o != TK_EOF; o++)
            if (t->kind == *o) hit = true;
        if (!hit || p->panic) {
            p->depth -= chain;
            return l;
        }
        if (too_deep(p)) {
            p->depth -= chain;
            return l;
        }
        chain++;
        p->depth++;
        advance(p);
        Node *n = node(p, kind, t);
        n->op = t->kind;
        n->a = l;
        n->b = next(p);
        l = n;
    }
}

static Node *multiplicative(Parser *p)
{
    static const TokKind ops[] = {TK_STAR, TK_SLASH, TK_PERCENT, TK_EOF};
    return binary_level(p, unary, ops, N_BINARY);
}
static Node *additive(Parser *p)
{
    static const TokKind ops[] = {TK_PLUS, TK_MINUS, TK_EOF};
    return binary_level(p, multiplicative, ops, N_BINARY);
}
static Node *comparison(Parser *p)
{
    static const TokKind ops[] = {TK_LT, TK_LE, TK_GT, TK_GE, TK_EOF};
    return binary_level(p, additive, ops, N_BINARY);
}
static Node *equality(Parser *p)
{
    static const TokKind ops[] = {TK_EQ, TK_NE, TK_EOF};
    return binary_level(p, comparison, ops, N_BINARY);
}
static Node *logic_and(Parser *p)
{
    static const TokKind ops[] = {TK_AND, TK_EOF};
    return binary_level(p, equality, ops, N_AND);
}
static Node *expression(Parser *p)
{
    static const TokKind ops[] = {TK_OR, TK_EOF};
    if (too_deep(p)) return node(p, N_ERROR, peek(p));
    p->depth++;
    Node *e = binary_level(p, logic_and, ops, N_OR);
    p->depth--;
    return e;
}

/* ------------------------------------------------------------ statements */

static Node *statement(Parser *p);

/* Error recovery: skips tokens to where parsing may resume, keeping nested brackets
 * together. At depth 0 it stops after a ';' or before a token `resumes_at` accepts.
 * Inside statements every bracket nests; between declarations only braces do, and a
 * block that closes back to depth 0 ends the skip (the declaration it belonged to). */
typedef bool (*resume_fn)(TokKind k, bool in_class);

static void synchronize(Parser *p, resume_fn resumes_at, bool in_class, bool declarations)
{
    int depth = 0;
    while (!check(p, TK_EOF)) {
        TokKind k = peek(p)->kind;
        if (depth == 0) {
            if (k == TK_SEMI) {
                advance(p);
                break;
            }
            if (resumes_at(k, in_class)) break;
        }
        bool opens = k == TK_LBRACE || (!declarations && (k == TK_LPAREN || k == TK_LBRACKET));
        bool closes = k == TK_RBRACE || (!declarations && (k == TK_RPAREN || k == TK_RBRACKET));
        if (opens) {
            depth++;
        } else if (closes && depth > 0) {
            depth--;
            if (declarations && depth == 0) {
                advance(p);
                break;
            }
        }
        advance(p);
    }
    p->panic = false;
}

/* Before a '}' or a keyword that starts a statement. */
static bool starts_statement(TokKind k, bool in_class)
{
    (void)in_class;
    return k == TK_RBRACE || k == TK_IF || k == TK_WHILE || k == TK_FOR || k == TK_RETURN || k == TK_BREAK ||
           k == TK_CONTINUE || k == TK_METHOD || k == TK_CLASS || k == TK_BEHAVIOR;
}

static void sync_statement(Parser *p) { synchronize(p, starts_statement, false, false); }

static Node *var_decl(Parser *p)
{
    Token *type = advance(p);
    Token *name = peek(p);
    Node *n = node(p, N_VARDECL, name);
    n->op = type->kind;
    if (!expect(p, TK_IDENT, "after the type (the name being declared)")) return n;
    n->name = copy_name(p, name);
    if (match(p, TK_ASSIGN)) n->a = expression(p);
    return n;
}

static bool is_assign_op(TokKind k)
{
    return k == TK_ASSIGN || k == TK_PLUSEQ || k == TK_MINUSEQ || k == TK_STAREQ || k == TK_SLASHEQ;
}

/* An expression, an assignment or a declaration, without its ';'. */
static Node *simple_statement(Parser *p)
{
    if (is_type_keyword(peek(p)->kind)) return var_decl(p);
    Token *start = peek(p);
    Node *e = expression(p);
    if (p->panic) return e;
    Token *t = peek(p);
    if (is_assign_op(t->kind)) {
        advance(p);
        if (e->kind != N_NAME && e->kind != N_MEMBER && e->kind != N_INDEX) {
            scr_diag_add(p->diags, t->line, t->col, "the left side of '%.*s' cannot be assigned to (a name, a member or a list item can)", t->len, t->start);
        }
        Node *n = node(p, N_ASSIGN, t);
        n->op = t->kind;
        n->a = e;
        n->b = expression(p);
        return n;
    }
    Node *n = node(p, N_EXPR, start);
    n->a = e;
    return n;
}

static Node *block(Parser *p)
{
    Token *t = peek(p);
    Node *b = node(p, N_BLOCK, t);
    if (!expect(p, TK_LBRACE, "to start a block")) return b;
    NodeVec stmts = {0};
    while (!check(p, TK_RBRACE) && !check(p, TK_EOF)) {
        int before = p->pos;
        TokKind k = peek(p)->kind;
        if (k == TK_METHOD || k == TK_CLASS || k == TK_BEHAVIOR) {
            /* A '}' is missing: end the block here so the declaration parses. */
            error_at(p, peek(p), "%s inside a block: is a '}' missing before it?", scr_token_kind_text(k));
            nv_finish(p, &stmts, b);
            return b;
        }
        nv_push(&stmts, statement(p));
        if (p->panic) sync_statement(p);
        if (p->pos == before && !check(p, TK_RBRACE)) advance(p); /* always progress */
    }
    expect(p, TK_RBRACE, "to close the block");
    p->panic = false;
    nv_finish(p, &stmts, b);
    return b;
}

static void end_statement(Parser *p, const char *what)
{
    if (p->panic) return;
    if (match(p, TK_SEMI)) return;
    char found[64];
    describe(peek(p), found, sizeof found);
    /* Point just after the previous token, where the ';' is missing. */
    Token *prev = &p->toks[p->pos > 0 ? p->pos - 1 : 0];
    if (peek(p)->line > prev->line) {
        /* The usual slip: the ';' at the end of a line. Say so and go on as if it were there. */
        scr_diag_add(p->diags, prev->line, prev->col + prev->len, "expected ';' after %s, found %s", what, found);
        return;
    }
    error_at(p, peek(p), "expected ';' after %s, found %s", what, found);
}

static Node *statement_at(Parser *p);

static Node *statement(Parser *p)
{
    if (too_deep(p)) return NULL;
    p->depth++;
    Node *n = statement_at(p);
    p->depth--;
    return n;
}

static Node *statement_at(Parser *p)
{
    Token *t = peek(p);
    Node *n;
    switch (t->kind) {
    case TK_LBRACE: return block(p);
    case TK_IF:
        advance(p);
        n = node(p, N_IF, t);
        if (!expect(p, TK_LPAREN, "after 'if'")) return n;
        n->a = expression(p);
        if (p->panic || !expect(p, TK_RPAREN, "after the condition")) return n;
        n->b = statement(p);
        if (p->panic) return n;
        if (match(p, TK_ELSE)) n->c = statement(p);
        return n;
    case TK_WHILE:
        advance(p);
        n = node(p, N_WHILE, t);
        if (!expect(p, TK_LPAREN, "after 'while'")) return n;
        n->a = expression(p);
        if (p->panic || !expect(p, TK_RPAREN, "after the condition")) return n;
        n->b = statement(p);
        return n;
    case TK_FOR:
        advance(p);
        n = node(p, N_FOR, t);
        if (!expect(p, TK_LPAREN, "after 'for'")) return n;
        if (!check(p, TK_SEMI)) n->a = simple_statement(p);
        if (p->panic || !expect(p, TK_SEMI, "after the loop's initialization")) return n;
        if (!check(p, TK_SEMI)) n->b = expression(p);
        if (p->panic || !expect(p, TK_SEMI, "after the loop's condition")) return n;
        if (!check(p, TK_RPAREN)) n->c = simple_statement(p);
        if (p->panic || !expect(p, TK_RPAREN, "after the loop's step")) return n;
        n->d = statement(p);
        return n;
    case TK_BREAK:
    case TK_CONTINUE:
        advance(p);
        n = node(p, t->kind == TK_BREAK ? N_BREAK : N_CONTINUE, t);
        end_statement(p, t->kind == TK_BREAK ? "'break'" : "'continue'");
        return n;
    case TK_RETURN:
        advance(p);
        n = node(p, N_RETURN, t);
        if (!check(p, TK_SEMI)) n->a = expression(p);
        end_statement(p, "'return'");
        return n;
    case TK_SEMI:
        advance(p);
        return NULL; /* an empty statement */
    case TK_METHOD:
    case TK_CLASS:
    case TK_BEHAVIOR:
        error_at(p, t, "%s inside a block: is a '}' missing before it?", scr_token_kind_text(t->kind));
        return NULL;
    default:
        n = simple_statement(p);
        end_statement(p, n->kind == N_VARDECL ? "the declaration" : n->kind == N_ASSIGN ? "the assignment" : "the expression");
        return n;
    }
}

/* ------------------------------------------------------------ declarations */

static Node *function_rest(Parser *p, Token *name, bool is_method)
{
    Node *f = node(p, N_FUNC, name);
    f->name = copy_name(p, name);
    f->flag = is_method;
    if (!expect(p, TK_LPAREN, is_method ? "after the method's name" : "after the function's name")) return f;
    NodeVec params = {0};
    if (!check(p, TK_RPAREN)) {
        do {
            Token *t = peek(p);
            TokKind hint = TK_VAR;
            if (is_type_keyword(t->kind)) {
                hint = t->kind;
                advance(p);
                t = peek(p);
            }
            if (!expect(p, TK_IDENT, "(a parameter name)")) break;
            Node *prm = node(p, N_NAME, t);
            prm->name = copy_name(p, t);
            prm->op = hint;
            for (int i = 0; i < params.n; i++)
                if (strcmp(params.v[i]->name, prm->name) == 0)
                    scr_diag_add(p->diags, t->line, t->col, "parameter '%s' appears twice", prm->name);
            nv_push(&params, prm);
        } while (match(p, TK_COMMA));
    }
    if (!p->panic) expect(p, TK_RPAREN, "after the parameters");
    nv_finish(p, &params, f);
    if (p->panic) {
        /* Skip to the body, if there is one, and parse it anyway. */
        while (!check(p, TK_EOF) && !check(p, TK_LBRACE) && !check(p, TK_SEMI) && !check(p, TK_RBRACE)) advance(p);
        p->panic = false;
        if (!check(p, TK_LBRACE)) return f;
    }
    f->a = block(p);
    return f;
}

/* Before a class or behavior, and inside one before a member or its closing '}'. */
static bool starts_declaration(TokKind k, bool in_class)
{
    return k == TK_CLASS || k == TK_BEHAVIOR || (in_class && (k == TK_METHOD || is_type_keyword(k) || k == TK_RBRACE));
}

static void sync_declaration(Parser *p, bool in_class) { synchronize(p, starts_declaration, in_class, true); }

static Node *class_decl(Parser *p)
{
    Token *kw = advance(p);
    Token *name = peek(p);
    Node *c = node(p, N_CLASS, name);
    c->flag = kw->kind == TK_BEHAVIOR;
    if (!expect(p, TK_IDENT, "after 'class' or 'behavior' (the type's name)")) return c;
    c->name = copy_name(p, name);
    if (!expect(p, TK_LBRACE, "after the type's name")) return c;
    NodeVec members = {0};
    while (!check(p, TK_RBRACE) && !check(p, TK_EOF)) {
        Token *t = peek(p);
        int before = p->pos;
        if (t->kind == TK_METHOD) {
            advance(p);
            Token *mname = peek(p);
            if (expect(p, TK_IDENT, "after 'method' (the method's name)")) nv_push(&members, function_rest(p, mname, true));
        } else if (is_type_keyword(t->kind)) {
            Node *m = var_decl(p);
            m->kind = N_MEMBERDECL;
            end_statement(p, "the member");
            nv_push(&members, m);
        } else if (t->kind == TK_IDENT && peek2(p)->kind == TK_LPAREN) {
            error_at(p, t, "a method starts with 'method': 'method %.*s(...)'", t->len, t->start);
        } else if (t->kind == TK_IDENT) {
            error_at(p, t, "a member starts with its type: 'real %.*s;', 'var %.*s;'", t->len, t->start, t->len, t->start);
        } else {
            char found[64];
            describe(t, found, sizeof found);
            error_at(p, t, "expected a member or a method in '%s', found %s", c->name, found);
        }
        if (p->panic) sync_declaration(p, true);
        if (p->pos == before && !check(p, TK_RBRACE)) advance(p);
    }
    expect(p, TK_RBRACE, "to close the type");
    p->panic = false;
    nv_finish(p, &members, c);
    return c;
}

static Node *declaration(Parser *p)
{
    Token *t = peek(p);
    if (t->kind == TK_CLASS || t->kind == TK_BEHAVIOR) return class_decl(p);
    if (is_type_keyword(t->kind)) {
        Node *g = var_decl(p);
        g->kind = N_GLOBAL;
        end_statement(p, "the global's declaration");
        return g;
    }
    if (t->kind == TK_IDENT && peek2(p)->kind == TK_LPAREN) {
        advance(p);
        return function_rest(p, t, false);
    }
    char found[64];
    describe(t, found, sizeof found);
    if (t->kind == TK_METHOD)
        error_at(p, t, "'method' outside a class: a function at the top level is 'name(params) { ... }'");
    else if (t->kind == TK_IDENT)
        error_at(p, t, "expected a declaration (a global 'real %.*s = ...;', a function '%.*s() { }', a class), found %s", t->len, t->start, t->len, t->start, found);
    else
        error_at(p, t, "expected a declaration (a global, a function, a class or a behavior), found %s", found);
    return NULL;
}

static bool tokenize(Parser *p, const char *src)
{
    Lexer lx;
    scr_lexer_init(&lx, src);
    int cap = 256;
    p->toks = malloc((size_t)cap * sizeof *p->toks);
    if (!p->toks) return false;
    p->ntoks = 0;
    for (;;) {
        Token t = scr_lexer_next(&lx);
        if (t.error) scr_diag_add(p->diags, t.line, t.col, "%s", t.error); /* the parser stays quiet on it */
        if (p->ntoks == cap) {
            cap *= 2;
            Token *nt = realloc(p->toks, (size_t)cap * sizeof *nt);
            if (!nt) return false;
            p->toks = nt;
        }
        p->toks[p->ntoks++] = t;
        if (t.kind == TK_EOF) break;
    }
    return true;
}

static Node *parse_with(const char *src, Arena *arena, Diags *diags, int mode)
{
    Parser p;
    memset(&p, 0, sizeof p);
    p.arena = arena;
    p.diags = diags;
    if (!tokenize(&p, src)) {
        free(p.toks);
        scr_diag_add(diags, 1, 1, "out of memory while reading the source");
        return NULL;
    }
    Node *root = node(&p, N_BLOCK, &p.toks[0]);
    NodeVec items = {0};
    if (mode == 2) { /* an override: section.key = expr */
        Token *sec = peek(&p);
        Node *s = node(&p, N_SECTION, sec);
        if (scr_token_is_word(sec->kind)) {
            advance(&p);
            s->name = copy_name(&p, sec);
            if (expect(&p, TK_DOT, "between section and key (section.key=value)")) {
                Token *key = peek(&p);
                if (scr_token_is_word(key->kind)) {
                    advance(&p);
                    Node *k = node(&p, N_KEY, key);
                    k->name = copy_name(&p, key);
                    if (expect(&p, TK_ASSIGN, "after the key (section.key=value)")) {
                        int errors = diags->n;
                        k->a = expression(&p);
                        k->flag = diags->n > errors;
                        match(&p, TK_SEMI);
                        if (!p.panic && !check(&p, TK_EOF)) error_at(&p, peek(&p), "unexpected text after the value");
                        NodeVec one = {0};
                        nv_push(&one, k);
                        nv_finish(&p, &one, s);
                    }
                } else {
                    expect(&p, TK_IDENT, "(the key, section.key=value)");
                }
            }
        } else {
            expect(&p, TK_IDENT, "(the section, section.key=value)");
        }
        nv_push(&items, s);
    }
    while (mode != 2 && !check(&p, TK_EOF)) {
        int before = p.pos;
        if (mode == 0) {
            nv_push(&items, declaration(&p));
            if (p.panic) sync_declaration(&p, false);
        } else {
            Token *t = peek(&p);
            if (t->kind == TK_IDENT && t->len == 7 && memcmp(t->start, "include", 7) == 0 && peek2(&p)->kind == TK_STRING) {
                advance(&p);
                Token *path = advance(&p);
                Node *inc = node(&p, N_INCLUDE, t);
                inc->str = scr_arena_alloc(arena, (size_t)path->len + 1);
                if (inc->str) inc->slen = scr_token_string_value(path, inc->str);
                end_statement(&p, "the include");
                nv_push(&items, inc);
            } else if (scr_token_is_word(t->kind) && peek2(&p)->kind == TK_LBRACE) {
                advance(&p);
                advance(&p);
                Node *s = node(&p, N_SECTION, t);
                s->name = copy_name(&p, t);
                NodeVec keys = {0};
                while (!check(&p, TK_RBRACE) && !check(&p, TK_EOF)) {
                    int b2 = p.pos;
                    Token *key = peek(&p);
                    if (!scr_token_is_word(key->kind)) {
                        char found[64];
                        describe(key, found, sizeof found);
                        error_at(&p, key, "expected a key ('name = value;') in section '%s', found %s", s->name, found);
                    } else {
                        advance(&p);
                        Node *k = node(&p, N_KEY, key);
                        k->name = copy_name(&p, key);
                        if (expect(&p, TK_ASSIGN, "after the key")) {
                            int errors = diags->n;
                            k->a = expression(&p);
                            k->flag = diags->n > errors; /* not evaluated: its error is reported */
                            end_statement(&p, "the value");
                            nv_push(&keys, k);
                        }
                    }
                    if (p.panic) sync_statement(&p);
                    if (p.pos == b2 && !check(&p, TK_RBRACE)) advance(&p);
                }
                expect(&p, TK_RBRACE, "to close the section");
                p.panic = false;
                nv_finish(&p, &keys, s);
                nv_push(&items, s);
            } else {
                char found[64];
                describe(t, found, sizeof found);
                error_at(&p, t, "expected a section ('name {') or 'include \"file\";', found %s", found);
                sync_declaration(&p, false);
            }
        }
        if (p.pos == before) advance(&p);
    }
    nv_finish(&p, &items, root);
    if (p.oom) scr_diag_add(diags, 1, 1, "out of memory while parsing");
    free(p.toks);
    return root;
}

Node *scr_parse_script(const char *src, Arena *arena, Diags *diags) { return parse_with(src, arena, diags, 0); }
Node *scr_parse_config(const char *src, Arena *arena, Diags *diags) { return parse_with(src, arena, diags, 1); }
Node *scr_parse_override(const char *src, Arena *arena, Diags *diags) { return parse_with(src, arena, diags, 2); }
