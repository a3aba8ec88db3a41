/* Tokens of the script and configuration language (docs/language.md, "Lexical structure"). */
#ifndef AUV_SCRIPT_LEXER_H
#define AUV_SCRIPT_LEXER_H

#include <stddef.h>

#define AUV_TOKENS(T)                                                                            \
    T(EOF, "end of file") T(ERROR, "invalid token") T(IDENT, "name") T(NUMBER, "number")          \
    T(STRING, "string") T(LPAREN, "'('") T(RPAREN, "')'") T(LBRACE, "'{'") T(RBRACE, "'}'")        \
    T(LBRACKET, "'['") T(RBRACKET, "']'") T(COMMA, "','") T(DOT, "'.'") T(SEMI, "';'")              \
    T(PLUS, "'+'") T(MINUS, "'-'") T(STAR, "'*'") T(SLASH, "'/'") T(PERCENT, "'%'")                \
    T(BANG, "'!'") T(ASSIGN, "'='") T(EQ, "'=='") T(NE, "'!='") T(LT, "'<'") T(LE, "'<='")          \
    T(GT, "'>'") T(GE, "'>='") T(AND, "'&&'") T(OR, "'||'") T(PLUSEQ, "'+='")                       \
    T(MINUSEQ, "'-='") T(STAREQ, "'*='") T(SLASHEQ, "'/='")                                          \
    T(CLASS, "'class'") T(BEHAVIOR, "'behavior'") T(METHOD, "'method'") T(IF, "'if'")               \
    T(ELSE, "'else'") T(WHILE, "'while'") T(FOR, "'for'") T(BREAK, "'break'")                       \
    T(CONTINUE, "'continue'") T(RETURN, "'return'") T(NEW, "'new'") T(NUL, "'null'")                \
    T(TRUE, "'true'") T(FALSE, "'false'") T(THIS, "'this'") T(REAL, "'real'")                       \
    T(STRINGT, "'string'") T(VECTOR, "'vector'") T(LIST, "'list'") T(VAR, "'var'")

typedef enum {
#define AUV_TOK_ENUM(name, text) TK_##name,
    AUV_TOKENS(AUV_TOK_ENUM)
#undef AUV_TOK_ENUM
} TokKind;

typedef struct Token {
    TokKind kind;
    const char *start; /* into the source */
    int len;
    int line, col;
    double num;        /* TK_NUMBER */
    const char *error; /* TK_ERROR: what is wrong */
} Token;

typedef struct Lexer {
    const char *src, *p;
    int line;
    const char *line_start;
} Lexer;

void scr_lexer_init(Lexer *lx, const char *src);
Token scr_lexer_next(Lexer *lx);
const char *scr_token_kind_text(TokKind k);
/* Decodes the escapes of a TK_STRING token into out (at least tok->len bytes); returns its length. */
size_t scr_token_string_value(const Token *t, char *out);
/* Is this token a word (a name or a keyword), so it can be a configuration key? */
int scr_token_is_word(TokKind k);

#endif
