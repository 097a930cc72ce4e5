/*
 * stlc's DAQP workspace kept from solve to solve (src/milp/daqp/mod.rs): a DAQPWorkspace and
 * its settings in one allocation owned by the Rust side, set up once (setup_daqp_main, as
 * daqp_quadprog does), then updated (daqp_update_ldp) when a problem differs from the one it
 * was set up for only in f and the bounds, so that DAQP's factor of H (and the
 * allocations) is not redone. Not part of DAQP: vendor/daqp stays upstream's sources.
 */
#include <stdlib.h>
#include <string.h>
#include "api.h"
#include "utils.h"

typedef struct {
    DAQPWorkspace work;
    DAQPSettings settings;
    int ready; /* work holds a set-up workspace (which stlc_daqp_release frees) */
} StlcDaqp;

/* The mask of daqp_quadprog's setup, for a problem solved from scratch */
#define STLC_DAQP_FRESH (DAQP_UPDATE_unconstrained | DAQP_UPDATE_eliminate)

StlcDaqp* stlc_daqp_new(void){
    return calloc(1, sizeof(StlcDaqp));
}

/* Frees the workspace (not s): as daqp_quadprog does after its solve */
void stlc_daqp_release(StlcDaqp* s){
    if(s == NULL || !s->ready) return;
    s->work.settings = NULL; /* Ours, not DAQP's to free */
    free_daqp_workspace(&s->work);
    free_daqp_ldp(&s->work);
    s->ready = 0;
}

void stlc_daqp_free(StlcDaqp* s){
    stlc_daqp_release(s);
    free(s);
}

/* Sets a workspace up for qp with settings (freeing the one held), as daqp_quadprog does.
 * Returns DAQP's setup flag (negative: nothing is held). */
int stlc_daqp_setup(StlcDaqp* s, DAQPProblem* qp, const DAQPSettings* settings, double* setup_time){
    int flag;
    stlc_daqp_release(s);
    memset(&s->work, 0, sizeof(DAQPWorkspace));
    s->settings = *settings;
    s->work.settings = &s->settings;
    flag = setup_daqp_main(qp, &s->work, setup_time, STLC_DAQP_FRESH);
    s->ready = flag >= 0;
    return flag;
}

/* Updates the held workspace to qp, which must have the H, sense and dimensions of the
 * problem it was set up for (f and the bounds differ, and A when rows is nonzero: its
 * images M are then formed again), so that the factor of H stays.
 * What a solve leaves behind is reset first to what a fresh setup starts from: the iterate
 * (zero) and the root working set of branch and bound (none), so that the search does not
 * start from the previous problem's. Returns DAQP's flag (negative: the caller sets up
 * afresh). */
int stlc_daqp_update(StlcDaqp* s, DAQPProblem* qp, const DAQPSettings* settings, int rows,
        double* setup_time){
    int i, flag;
    DAQPtimer timer;
    if(!s->ready) return DAQP_EXIT_UNSUPPORTED;
    tic(&timer);
    s->settings = *settings;
    s->work.settings = &s->settings;
    s->work.x = s->work.u;
    for(i = 0; i < s->work.n; i++) s->work.u[i] = 0;
    if(s->work.bnb != NULL) s->work.bnb->n_root_WS = 0;
    flag = daqp_update_ldp(DAQP_UPDATE_v | DAQP_UPDATE_d | DAQP_UPDATE_sense | STLC_DAQP_FRESH |
            (rows ? DAQP_UPDATE_M : 0), &s->work, qp);
    toc(&timer);
    *setup_time = get_time(&timer);
    if(flag < 0) stlc_daqp_release(s);
    return flag;
}

/* Solves the held workspace's problem (daqp_solve) */
void stlc_daqp_solve(StlcDaqp* s, DAQPResult* res){
    daqp_solve(res, &s->work);
}
