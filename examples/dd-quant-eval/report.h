// dd-quant-eval's outputs: the results table on stdout, the CSV file, the sensitivity ranking.
#pragma once
#include <cstdio>
#include <string>
#include <vector>

#include "evaluate.h"

namespace ddqe {

// The reference row has no error columns (it is what the others are compared with).
void print_table(FILE* out, const EvalRow& reference, const std::vector<EvalRow>& rows);
// Header: kind,variant,bpw,bpw_quantized,params,quantized_params,file_bytes,weight_bytes,
// activation_peak_bytes,peak_bytes,seconds,absrel,delta1,max_abs_dspix,mean_abs_dspix,edge_cr,
// delta_edge_cr,sky_changed_pct,scale_change_pct,absrel_same_scale. Written atomically.
void write_csv(const std::string& path, const EvalRow& reference, const std::vector<EvalRow>& rows);
extern const char* const kCsvHeader;
// Groups ranked by the error they add, the most harmful first.
void print_ranking(FILE* out, const std::vector<EvalRow>& groups, const std::string& low_type);

} // namespace ddqe
